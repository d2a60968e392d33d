"""Invariances every exact method must respect, on random valid manipulators (hypothesis).

Random arms of 1 to 4 links (lengths, sections, slenderness, materials, joint bodies, postures,
rigid, elastic or pinned joints, all three theories). The references are the arm itself under a
transformation that cannot change its natural frequencies, and the null-vector residual, which
needs no reference at all. Seeded and derandomised, with modest example counts.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import analytic
from analytic.paper.matrix import characteristic_matrix
from flexmodes import Box, Circle, Joint, Link, Manipulator, Material, Rectangle, Tube

METHODS_UNDER_TEST = ("paper", "dynamic-stiffness")

#: The same structure computed twice (mirrored, or turned about the base): its matrices agree
#: to rounding, its roots are refined to a few ulps.
SAME_STRUCTURE_RTOL = 1e-9
#: ||M c|| / (||M|| ||c||) of a refined null vector (~1e-15), in the common basis.
RESIDUAL_RTOL = 1e-10
#: Modes per case: enough to pass several regime breakpoints and axial modes.
MODES = 12

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

MATERIALS = (
    Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3),
    Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33),
)


@st.composite
def links(draw) -> Link:
    length = draw(st.floats(0.2, 2.0))
    slenderness = 10 ** draw(st.floats(math.log10(3.0), math.log10(1000.0)))
    h = length / slenderness
    kind = draw(st.sampled_from(["rectangle", "box", "circle", "tube"]))
    if kind == "rectangle":
        section = Rectangle(width=h * draw(st.floats(0.3, 4.0)), thickness=h)
    elif kind == "box":
        section = Box(width=h * draw(st.floats(0.5, 2.0)), thickness=h, wall=h * 0.08)
    elif kind == "circle":
        section = Circle(diameter=h)
    else:
        section = Tube(diameter=h, wall=h * draw(st.floats(0.05, 0.4)))
    material = draw(st.sampled_from(MATERIALS))
    mass = material.density * section.area * length
    tip_mass = mass * draw(st.sampled_from([0.0, 0.1, 1.0, 10.0]))
    tip_inertia = tip_mass * length**2 * draw(st.sampled_from([0.0, 1e-3, 0.1]))
    return Link(
        length=length,
        material=material,
        section=section,
        tip_mass=tip_mass,
        tip_inertia=tip_inertia,
    )


@st.composite
def manipulators(draw) -> Manipulator:
    n = draw(st.integers(1, 4))
    arm = [draw(links()) for _ in range(n)]
    joints = []
    for i in range(n):
        angle = draw(st.floats(-180.0, 180.0)) if i else 0.0
        kind = draw(st.sampled_from(["rigid", "rigid", "elastic", "pin"] if i else ["rigid"]))
        if kind == "elastic":
            stiffness = 10 ** draw(st.floats(2.0, 11.0))
        else:
            stiffness = None if kind == "rigid" else 0.0
        joints.append(Joint(angle_deg=angle, stiffness=stiffness))
    if draw(st.booleans()):
        joints[0] = Joint(stiffness=draw(st.sampled_from([0.0, 1e4, 1e8])))
    return Manipulator(name="random", links=tuple(arm), joints=tuple(joints))


theories = st.sampled_from(["timoshenko", "euler-bernoulli", "inextensible"])


def _modes(case: Manipulator, theory: str, method: str) -> analytic.ExactModes:
    return analytic.natural_modes(case, theory=theory, modes=MODES, method=method)


@SETTINGS
@given(case=manipulators(), theory=theories)
def test_modes_are_ordered_residual_free_and_count_the_pins(case, theory) -> None:
    for method in METHODS_UNDER_TEST:
        found = _modes(case, theory, method)
        w = found.omega
        assert w.shape == (MODES,) and np.all(np.isfinite(w))
        assert np.all(np.diff(w) >= 0)
        pins = min(case.n_pins, MODES)
        assert np.all(w[:pins] == 0.0) and np.all(w[pins:] > 0)
        m = characteristic_matrix(case, theory, w)
        c = found.coefficients.reshape(MODES, -1)
        res = np.linalg.norm(np.einsum("mij,mj->mi", m, c), axis=1)
        scale = np.linalg.norm(m, ord=2, axis=(1, 2)) * np.linalg.norm(c, axis=1)
        assert np.all(res <= RESIDUAL_RTOL * scale)


@SETTINGS
@given(case=manipulators(), theory=theories)
def test_mirror_image_has_the_same_frequencies(case, theory) -> None:
    """theta_i -> -theta_i for every joint reflects the arm in its base axis."""
    mirror = replace(case, joints=tuple(replace(j, angle_deg=-j.angle_deg) for j in case.joints))
    for method in METHODS_UNDER_TEST:
        a, b = _modes(case, theory, method).omega, _modes(mirror, theory, method).omega
        np.testing.assert_allclose(b, a, rtol=SAME_STRUCTURE_RTOL, atol=0.0)


@SETTINGS
@given(case=manipulators(), theory=theories, turn=st.floats(-180.0, 180.0))
def test_base_angle_changes_nothing(case, theory, turn) -> None:
    """theta_1 turns the whole arm about O_1 (no gravity): nothing changes."""
    turned = replace(case, joints=(replace(case.joints[0], angle_deg=turn), *case.joints[1:]))
    for method in METHODS_UNDER_TEST:
        a, b = _modes(case, theory, method).omega, _modes(turned, theory, method).omega
        np.testing.assert_allclose(b, a, rtol=SAME_STRUCTURE_RTOL, atol=0.0)


def _wire_and_three_blocks() -> Manipulator:
    """The example hypothesis shrank ``test_base_angle_changes_nothing`` to on main: a 1 mm
    square steel wire carrying a 0.1 m round bar and two square blocks of side 1/sqrt(10) m
    (slenderness 1000, 10, sqrt(10)), all 1 m long, rigid joints. Its first root (2.06e-4 Hz)
    lies far below the blocks' own frequencies, and the paper method's lower bound gave up
    ('no lower bound on the lowest natural frequency was found') before the secant step was
    allowed to stay long where the rounding of log det forces it."""
    steel = MATERIALS[0]
    side = 10**-0.5
    sections = (
        Rectangle(width=1e-3, thickness=1e-3),
        Circle(diameter=0.1),
        Rectangle(width=side, thickness=side),
        Rectangle(width=side, thickness=side),
    )
    return Manipulator(
        name="wire and three blocks",
        links=tuple(Link(length=1.0, material=steel, section=s) for s in sections),
        joints=tuple(Joint() for _ in sections),
    )


@pytest.mark.parametrize("turn", [90.0, -137.5])
def test_base_angle_changes_nothing_on_a_wire_carrying_three_blocks(turn) -> None:
    case = _wire_and_three_blocks()
    turned = replace(case, joints=(replace(case.joints[0], angle_deg=turn), *case.joints[1:]))
    reference = _modes(case, "timoshenko", "dynamic-stiffness").omega
    for method in METHODS_UNDER_TEST:
        a, b = _modes(case, "timoshenko", method).omega, _modes(turned, "timoshenko", method).omega
        np.testing.assert_allclose(b, a, rtol=SAME_STRUCTURE_RTOL, atol=0.0)
        # and the two methods agree on it (both at the default rtol 1e-12 on its roots)
        np.testing.assert_allclose(a, reference, rtol=SAME_STRUCTURE_RTOL, atol=0.0)
