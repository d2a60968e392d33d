"""Convergence rates, fitted as log-log slopes (in the style of scikit-fem's
tests/test_convergence_h2.py): refine 4 -> 8 -> 16 -> 32 elements a link and fit the slope of the
relative error of each of the first ten frequencies.

The reference is Richardson-extrapolated from 128 and 256 elements a link,
f* = (16 f_256 - f_128) / 15, which assumes the h^4 rate it then helps to confirm; its own error
(the next term, and round-off) is below 1e-10 relative here, far below the errors fitted
(>= 1e-9 at 32 elements). Conforming elements give upper bounds, so every error is positive.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import fem
from flexmodes.cases import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"
MESHES = np.array([4, 8, 16, 32])

#: Cubic Hermite bending, the completed interdependent Timoshenko element and the quadratic
#: axial field all converge as h^4; 3.5 leaves room for the pre-asymptotic coarse meshes.
MIN_SLOPE = 3.5

#: The plain linear bar converges as h^2 (its first-order error is h^2 omega^2 / 12).
LINEAR_BAR_SLOPE = (1.8, 2.2)


def _frequencies(man, theory: str, elements: int, axial: str = "quadratic") -> np.ndarray:
    model = fem.assemble(man, theory=theory, elements=elements, axial=axial)
    return fem.eigen(model, modes=10).frequencies_hz


def _slopes(errors: np.ndarray, meshes: np.ndarray = MESHES) -> np.ndarray:
    """-d log(error) / d log(elements), least squares, one per column of ``errors``."""
    return np.array(
        [-np.polyfit(np.log(meshes), np.log(errors[:, k]), 1)[0] for k in range(errors.shape[1])]
    )


def _errors(man, theory: str, axial: str = "quadratic") -> np.ndarray:
    coarse = _frequencies(man, theory, 128, axial)
    fine = _frequencies(man, theory, 256, axial)
    reference = (16.0 * fine - coarse) / 15.0
    return np.array([_frequencies(man, theory, n, axial) / reference - 1.0 for n in MESHES])


@pytest.fixture(scope="module")
def two_link():
    return load_case(CASES / "two_link_paper.toml").with_angles([45.0])


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
@pytest.mark.parametrize("thickening", [1.0, 25.0])
def test_two_link_arm_converges_as_h4_in_every_mode(two_link, theory, thickening):
    """theta_2 = 45 deg couples axial and bending motion in every mode."""
    man = two_link.thickened(thickening)
    errors = _errors(man, theory)
    assert np.all(errors > 0), "conforming elements must approach from above"
    slopes = _slopes(errors)
    assert np.all(slopes >= MIN_SLOPE), f"slopes {np.round(slopes, 2)}"


def test_the_thickened_arm_shows_the_timoshenko_effect(two_link):
    """At thickening 25 shear and rotary inertia are visible: the convergence test above is
    not merely the Euler-Bernoulli one again."""
    man = two_link.thickened(25.0)
    t = _frequencies(man, "timoshenko", 64)
    eb = _frequencies(man, "euler-bernoulli", 64)
    assert np.all(t < eb)
    assert np.max(1 - t / eb) > 1e-3


def test_timoshenko_thick_cantilever_converges_as_h4():
    """L/h = 5: shear energy is a large share, so an element whose shear strain is constant
    (the interdependent element without its bubbles) would show h^2 here."""
    man = load_case(CASES / "cantilever_thick.toml")
    slopes = _slopes(_errors(man, "timoshenko"))
    assert np.all(slopes >= MIN_SLOPE), f"slopes {np.round(slopes, 2)}"


def _bar_errors(axial: str) -> np.ndarray:
    """Relative errors of the axial modes of the slender cantilever against (2m - 1) c / (4L)."""
    man = load_case(CASES / "cantilever_slender.toml")
    link = man.links[0]
    exact = (2 * np.arange(1, 4) - 1) * link.material.wave_speed / (4 * link.length)
    meshes = np.array([4, 8, 16, 32])
    rows = []
    for n in meshes:
        model = fem.assemble(man, theory="euler-bernoulli", elements=n, axial=axial)
        sol = fem.eigen(model, modes=min(40, model.n_dof))
        axial_share = fem.axial_energy_fraction(model, sol.vectors)
        f = sol.frequencies_hz[axial_share > 0.5][:3]
        rows.append(f / exact - 1.0)
    return np.array(rows)


def test_axial_field_is_fourth_order_and_the_linear_bar_second():
    """The clamped-free bar, f = (2m - 1) c / (4L) (docs/FORMULATION.md)."""
    meshes = np.array([4, 8, 16, 32])
    quadratic = _slopes(_bar_errors("quadratic"), meshes)
    linear = _slopes(_bar_errors("linear"), meshes)
    assert np.all(quadratic >= MIN_SLOPE), f"quadratic axial slopes {np.round(quadratic, 2)}"
    lo, hi = LINEAR_BAR_SLOPE
    assert np.all((linear > lo) & (linear < hi)), f"linear bar slopes {np.round(linear, 2)}"


def test_linear_bar_pollutes_coupled_modes_of_a_thick_arm(two_link):
    """Where axial and bending couple, the O(h^2) bar drags coupled modes below h^4: the
    reason for the quadratic field, and a check that the slope test above can fail."""
    man = two_link.thickened(100.0)
    slopes = _slopes(_errors(man, "euler-bernoulli", axial="linear"))
    assert np.min(slopes) < 3.0, f"slopes {np.round(slopes, 2)}"
    assert math.isfinite(np.min(slopes))
