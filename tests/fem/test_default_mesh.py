"""The default mesh gives every requested frequency of every bundled case to 1e-6 of exact.

The mesh is chosen for each request (fem.mesh.default_mesh: enough elements on each link for
the wavenumber of a frequency no lower than the highest requested mode's). Reference: the exact
solver (dynamic stiffness, ~1e-12), reached through the solver registry as an outside reference
(fem itself never imports analytic). Every case file, all three theories; the multi-link arms
also at theta_2..theta_n = 0, 45 and 90 deg and, for the three-link arm, at the paper's postures
(45, 90) and (90, -90). Beyond the frequencies: no warning, and the error estimate fem states
for each mode is never far below the actual error (UNDERESTIMATE, where the error is above the
reference's own noise).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

import fem
from flexmodes.cases import load_case
from flexmodes.errors import AccuracyWarning
from flexmodes.solvers import solve as dispatch

CASES = Path(__file__).resolve().parents[2] / "cases"

#: 200 modes cost fem 70 to 155 s (17000 DOFs, ARPACK with 401 Lanczos vectors, twice for the
#: half-mesh estimate): on demand only, with the fuzz test's long profile.
LONG = os.environ.get("FLEXMODES_FUZZ_PROFILE", "") == "long"

#: The accuracy fem promises.
TARGET = fem.PROMISED_RTOL

#: The stated estimate against the actual error: the error law is the leading term of the
#: elements' asymptotic error (tests/fem/test_error_law.py), and fem states the larger of its
#: energy-weighted value and its bound over the links, so it may exceed the actual error
#: (by up to ~30 here, for modes living in one link) but is never far below it; below NOISE
#: the exact solver's own error (~1e-12) and fem's round-off blur the comparison.
UNDERESTIMATE = 3.0
NOISE = 1e-10


def _configurations():
    for path in sorted(CASES.glob("*.toml")):
        man = load_case(path)
        yield pytest.param(man, id=path.stem)
        if man.n_links > 1:
            for a in (0.0, 45.0, 90.0):
                yield pytest.param(man.with_angles([a] * (man.n_links - 1)), id=f"{path.stem}@{a}")
        if man.n_links == 3:
            for posture in ((45.0, 90.0), (90.0, -90.0)):
                yield pytest.param(man.with_angles(list(posture)), id=f"{path.stem}@{posture}")


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
@pytest.mark.parametrize("man", list(_configurations()))
def test_default_mesh_is_within_1e6_of_exact(man, theory):
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        res = fem.solve(man, theory=theory, modes=10)
    exact = dispatch(man, solver="analytic", theory=theory, modes=10).frequencies_hz
    error = np.abs(res.frequencies_hz / exact - 1.0)
    assert np.all(error < TARGET), f"worst {error.max():.2e} at mode {error.argmax() + 1}"
    assert res.accuracy.met
    stated = res.accuracy.frequency_error
    seen = error > NOISE
    assert np.all(stated[seen] > error[seen] / UNDERESTIMATE), (stated, error)


@pytest.mark.parametrize(
    "modes",
    [
        50,
        pytest.param(
            200, marks=pytest.mark.skipif(not LONG, reason="FLEXMODES_FUZZ_PROFILE=long only")
        ),
    ],
)
def test_many_modes_still_meet_1e6(modes):
    """The mesh grows with the request: 50 and 200 modes of the two-link arm (the fixed 192
    elements a link of earlier releases gave 1.5e-5 at 50 modes)."""
    man = load_case(CASES / "two_link_paper.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        res = fem.solve(man, theory="euler-bernoulli", modes=modes)
    exact = dispatch(man, solver="analytic", theory="euler-bernoulli", modes=modes).frequencies_hz
    error = np.abs(res.frequencies_hz / exact - 1.0)
    assert np.all(error < TARGET), f"worst {error.max():.2e} at mode {error.argmax() + 1}"


def _thin_thick_arm():
    from flexmodes import Joint, Link, Manipulator, Material, Rectangle

    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)

    def link(length: float, h: float, m: float = 0.0, j: float = 0.0) -> Link:
        sec = Rectangle(width=0.03, thickness=h)
        return Link(length=length, material=alu, section=sec, tip_mass=m, tip_inertia=j)

    return Manipulator(
        name="thin links, thick link",
        links=(
            link(1.02455, 0.00154),
            link(0.73399, 0.0015655),
            link(0.83055, 0.146695, 1.839, 8.856e-3),
        ),
        joints=(
            Joint(stiffness=5.2344e4),
            Joint(angle_deg=96.666),
            Joint(angle_deg=119.259),
        ),
    )


def test_default_mesh_on_thin_links_carrying_a_thick_one() -> None:
    """Two thin links (L/h ~ 500) carrying a thick one (L/h = 5.7, E I 1e6 times theirs), found
    in 4 of 300 random arms: it drifted by 5e-4 at 192 elements a link and 10 % at 512, as
    rounding in the assembled stiffness grew with the mesh. Reference: 32 elements a link,
    where rounding had not set in yet (16 and 32 differ by 3e-6 at most, so with h^4
    convergence 32 is within 2e-7 of converged), and the exact solver."""
    arm = _thin_thick_arm()
    coarse = fem.solve(arm, theory="euler-bernoulli", modes=4, elements=16).frequencies_hz
    ref = fem.solve(arm, theory="euler-bernoulli", modes=4, elements=32).frequencies_hz
    np.testing.assert_allclose(coarse, ref, rtol=5e-6)
    default = fem.solve(arm, theory="euler-bernoulli", modes=4).frequencies_hz
    np.testing.assert_allclose(default, ref, rtol=TARGET)
    exact = dispatch(arm, solver="analytic", theory="euler-bernoulli", modes=4).frequencies_hz
    np.testing.assert_allclose(default, exact, rtol=TARGET)
    for elements in (192, 512):
        fine = fem.solve(arm, theory="euler-bernoulli", modes=4, elements=elements)
        np.testing.assert_allclose(fine.frequencies_hz, exact, rtol=TARGET)
