"""The elements' error law, f_h / f - 1 = C (k h)^4 with C = 1/1440 (fem.mesh), measured.

Single steel cantilevers from L/h = 1000 to 2 on 16 and 32 elements: for every mode with
k h < 1 (k the wavenumber of its kind, bending or axial, at the exact frequency) the measured
C = (f_h / f - 1) / (k h)^4. Reference: the exact solver (dynamic stiffness, ~1e-12), reached
through the solver registry. The cubic Hermite beam and the quadratic bar have C = 1/1440 to
leading order (their eigenvalue error (k h)^4 / 720); the completed Timoshenko element stays
at or below it, falling as shear takes over (~1/2000 at L/h = 2).
"""

from __future__ import annotations

import numpy as np
import pytest

import fem
from fem.mesh import ERROR_CONSTANT, frequency_bound, lower_count, resolution, wavenumbers
from flexmodes.model import Joint, Link, Manipulator, Material, Rectangle
from flexmodes.solvers import solve as dispatch

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)

#: The (k h)^6 term: at k h <= 1 it moves the measured C by a few percent below the leading one.
LEADING_TERM = 0.05

#: Below this error the exact solver's own accuracy (~1e-12) blurs the measured C.
RESOLVED = 1e-9


def _cantilever(slenderness: float) -> Manipulator:
    link = Link(
        length=1.0, material=STEEL, section=Rectangle(width=0.05, thickness=1 / slenderness)
    )
    return Manipulator(name=f"cantilever L/h = {slenderness}", links=(link,), joints=(Joint(),))


def _measured_constants(arm: Manipulator, theory: str, elements: int) -> np.ndarray:
    link = arm.links[0]
    # No more modes than elements: above that the highest ones have k h > 3, where fem
    # warns or refuses (one element per wavelength); C is measured at k h < 1 only.
    res = fem.solve(arm, theory=theory, modes=min(20, elements), elements=elements)
    exact = dispatch(arm, solver="analytic", theory=theory, modes=40).frequencies_hz
    f = res.frequencies_hz
    nearest = exact[np.abs(exact[None, :] - f[:, None]).argmin(axis=1)]
    error = f / nearest - 1.0
    bending, axial = wavenumbers(link, 2 * np.pi * nearest, theory)
    k = np.where(res.axial_energy_fraction > 0.5, axial, bending)
    kh = k * link.length / elements
    keep = (kh < 1.0) & (error > RESOLVED)
    return error[keep] / kh[keep] ** 4


@pytest.mark.parametrize("theory", ["euler-bernoulli", "inextensible"])
@pytest.mark.parametrize("slenderness", [1000.0, 10.0, 4.0])
def test_hermite_beam_and_quadratic_bar_have_c_1_over_1440(slenderness, theory):
    c = np.concatenate([_measured_constants(_cantilever(slenderness), theory, e) for e in (16, 32)])
    assert len(c) >= 5
    assert np.all(c <= ERROR_CONSTANT * (1 + 1e-3)), c
    assert np.all(c >= ERROR_CONSTANT * (1 - LEADING_TERM)), c


@pytest.mark.parametrize("slenderness", [1000.0, 10.0, 4.0, 2.0])
def test_timoshenko_element_stays_below_the_law(slenderness):
    c = np.concatenate(
        [_measured_constants(_cantilever(slenderness), "timoshenko", e) for e in (16, 32)]
    )
    assert len(c) >= 5
    assert np.all(c <= ERROR_CONSTANT * (1 + 1e-3)), c
    assert np.all(c > 0.0)  # conforming: frequencies from above


def test_resolution_is_the_law_at_the_larger_wavenumber():
    arm = _cantilever(10.0)
    omega = np.array([1e3, 1e4, 1e5])
    got = resolution(arm, theory="euler-bernoulli", elements=(8,), omega=omega)[0]
    kb, ka = wavenumbers(arm.links[0], omega, "euler-bernoulli")
    np.testing.assert_allclose(got, ERROR_CONSTANT * (np.maximum(kb, ka) / 8) ** 4, rtol=1e-14)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_the_frequency_bound_is_above_the_requested_mode(theory):
    """The count of fem.mesh.lower_count never exceeds the exact count, so the bound lies at
    or above the modes-th frequency (checked on a three-link arm with bodies and a pin)."""
    links = tuple(
        Link(
            length=length,
            material=STEEL,
            section=Rectangle(width=0.03, thickness=h),
            tip_mass=m,
            tip_inertia=0.01 * m,
        )
        for length, h, m in ((1.0, 0.02, 5.0), (0.7, 0.01, 1.0), (0.4, 0.05, 0.5))
    )
    arm = Manipulator(
        name="three links",
        links=links,
        joints=(Joint(), Joint(angle_deg=40.0, stiffness=0.0), Joint(angle_deg=-70.0)),
    )
    exact = dispatch(arm, solver="analytic", theory=theory, modes=40).omega
    for modes in (1, 5, 20, 40):
        bound = frequency_bound(arm, theory=theory, modes=modes)
        assert bound >= exact[modes - 1]
        # and the count it rests on holds at every exact frequency
        assert lower_count(arm, float(exact[modes - 1]) * (1 - 1e-12), theory) <= modes - 1
