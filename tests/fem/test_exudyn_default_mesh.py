"""The default mesh of the exudyn models: its rule, and its accuracy on every bundled case.

The reference is the exact solver (``flexmodes.solvers.solve(..., solver="analytic")``, the
dynamic-stiffness method refined to near machine precision), which is what a user compares
``--solver exudyn`` against. The issue's requirement: the first 10 frequencies of every
bundled case (cases/*.toml), both theories, within 1e-5 of converged at the default mesh;
checked in the postures theta_2 .. theta_n = 0, 45 and 90 deg and, for the three-link arm,
(45, 90) and (90, -90) (the paper's postures). No allowance is added for exudyn's rounding
noise: the mesh rule keeps it below the target (fem/exudyn_model.py, "Default mesh").
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest

from fem import exudyn_model as em
from flexmodes.cases import load_case
from flexmodes.model import Manipulator
from flexmodes.results import ModalResult
from flexmodes.solvers import solve as solve_with

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli")
MODES = 10

#: The issue's requirement for the default mesh: the first 10 frequencies within 1e-5.
TARGET = 1e-5
#: The pre-solve's omega_m overestimates the exact one (both elements converge from above) by
#: about c (k h)^4 at 16 elements a link: measured 4e-7 (three-link arm) to 1.4e-2 (slender
#: cantilever, Timoshenko, k L = 27); more would only add elements, not lose accuracy.
PRESOLVE_OVERSHOOT = 0.1
#: The Timoshenko wavenumber solves its dispersion relation to rounding of its terms.
DISPERSION_TOL = 1e-12


def _postures(manipulator: Manipulator) -> list[tuple[float, ...] | None]:
    if manipulator.n_links == 1:
        return [None]
    out: list[tuple[float, ...] | None] = [
        (a,) * (manipulator.n_links - 1) for a in (0.0, 45.0, 90.0)
    ]
    if manipulator.n_links == 3:
        out += [(45.0, 90.0), (90.0, -90.0)]
    return out


BUNDLED = [
    (path.name, posture)
    for path in sorted(CASES.glob("*.toml"))
    for posture in _postures(load_case(path))
]


@functools.cache
def _arm(case: str, posture: tuple[float, ...] | None) -> Manipulator:
    arm = load_case(CASES / case)
    return arm if posture is None else arm.with_angles(list(posture))


@functools.cache
def _solved(
    case: str, posture: tuple[float, ...] | None, theory: str
) -> tuple[ModalResult, np.ndarray]:
    """exudyn at its default mesh and the exact frequencies (Hz), shared by the tests."""
    arm = _arm(case, posture)
    exact = solve_with(arm, solver="analytic", theory=theory, modes=MODES).frequencies_hz
    return em.solve(arm, theory=theory, modes=MODES), exact


def test_every_bundled_case_and_posture_is_covered():
    assert len(BUNDLED) == 3 + 3 + 5
    assert {case for case, _ in BUNDLED} == {p.name for p in CASES.glob("*.toml")}


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize(("case", "posture"), BUNDLED)
def test_default_mesh_is_within_target_of_the_exact_solver(case, posture, theory):
    result, exact = _solved(case, posture, theory)
    assert result.details["mesh"] == "adaptive"
    error = np.abs(result.frequencies_hz / exact - 1.0)
    assert error.max() <= TARGET, (result.details["elements"], error)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize(("case", "posture"), BUNDLED)
def test_default_mesh_follows_the_rule(case, posture, theory):
    """N_i = clamp(ceil(C k_i L_i) + margin, lower, upper) with k_i the largest wavenumber of
    link i at the pre-solve's highest frequency, an overestimate of the exact one."""
    result, exact = _solved(case, posture, theory)
    arm = _arm(case, posture)
    d = result.details
    omega = d["mesh_presolve_omega"]
    exact_omega = 2 * math.pi * exact[-1]
    assert exact_omega <= omega <= exact_omega * (1.0 + PRESOLVE_OVERSHOOT)
    lengths = np.array([link.length for link in arm.links])
    kl = em.link_wavenumbers(arm, theory=theory, omega=omega) * lengths
    assert np.allclose(d["mesh_wavenumbers"], kl, rtol=1e-12, atol=0)
    wanted = np.ceil(em.MESH_FACTOR[theory] * kl).astype(int) + em.MESH_MARGIN
    assert d["elements"] == np.clip(wanted, em.MIN_ELEMENTS, em.MAX_ELEMENTS).tolist()
    assert d["mesh_capped"] is False
    assert len(d["nodes_per_link"]) == arm.n_links


@pytest.mark.parametrize("shift", [-6, -3, 3, 6])
@pytest.mark.parametrize("posture", [(0.0,), (45.0,), (90.0,)])
def test_the_slender_arm_meets_the_target_near_the_default_mesh_too(posture, shift):
    """The Timoshenko two-link arm's first mode carries rounding noise that scatters with the
    mesh (to 6e-6 at 50 to 70 elements a link, fem/exudyn_model.py "Accuracy"): the default
    mesh meets the target by its rule, not by a lucky draw, so its neighbours meet it too."""
    case = "two_link_paper.toml"
    result, exact = _solved(case, posture, "timoshenko")
    elements = [n + shift for n in result.details["elements"]]
    f = em.solve(_arm(case, posture), theory="timoshenko", modes=MODES, elements=elements)
    error = np.abs(f.frequencies_hz / exact - 1.0)
    assert error.max() <= TARGET, (elements, error)


def test_given_elements_mean_every_link():
    arm = _arm("three_link_industrial.toml", (45.0, 90.0))
    result = em.solve(arm, theory="euler-bernoulli", modes=4, elements=6)
    assert result.details["mesh"] == "given"
    assert result.details["elements"] == [6, 6, 6]
    assert "mesh_wavenumbers" not in result.details


def test_more_modes_never_get_fewer_elements_and_the_cap_is_reported(monkeypatch):
    """The cap itself (em.MAX_ELEMENTS, 4000) would take some 280 modes to reach; lowered
    to 200 here, where 30 modes reach it."""
    monkeypatch.setattr(em, "MAX_ELEMENTS", 200)
    arm = load_case(CASES / "cantilever_slender.toml")
    meshes = [em.default_mesh(arm, theory="timoshenko", modes=m) for m in (2, 10, 30)]
    counts = [mesh.elements[0] for mesh in meshes]
    assert counts == sorted(counts)
    assert counts[0] < counts[1] < em.MAX_ELEMENTS
    # the 30th mode (k L ~ 90) would need some 430 elements: cut to the bound, and said so
    assert counts[2] == em.MAX_ELEMENTS
    assert [mesh.capped for mesh in meshes] == [False, False, True]
    # its pre-solve was refined once: 30 elements cannot resolve k L ~ 90
    assert meshes[2].presolve_elements > 30


def test_links_of_different_stiffness_get_different_meshes():
    """Thickening link 2 tenfold lowers its wavenumber at a given frequency."""
    arm = _arm("two_link_paper.toml", (45.0,))
    stiff = arm.links[1].thickened(10.0)
    mixed = Manipulator(name="mixed", links=(arm.links[0], stiff), joints=arm.joints)
    mesh = em.default_mesh(mixed, theory="timoshenko", modes=MODES)
    assert mesh.elements[1] < mesh.elements[0]


# --------------------------------------------------------------------------------------------
# The wavenumbers
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["cantilever_thick.toml", "two_link_paper.toml"])
@pytest.mark.parametrize("omega", [10.0, 1e3, 1e5])
def test_wavenumbers_solve_the_dispersion_relations(case, omega):
    """Timoshenko: mu = -lambda_2^2 solves E I mu^2 + omega^2 rho I (1 + a) mu
    + omega^2 (omega^2 rho^2 I / (k G) - rho S) = 0, a = E / (k G) (docs/FORMULATION.md),
    and is its more negative root; Euler-Bernoulli: alpha^4 = omega^2 rho S / (E I); the
    axial omega / c where it is the larger."""
    arm = load_case(CASES / case)
    k_t = em.link_wavenumbers(arm, theory="timoshenko", omega=omega)
    k_e = em.link_wavenumbers(arm, theory="euler-bernoulli", omega=omega)
    for link, kt, ke in zip(arm.links, k_t, k_e, strict=True):
        axial = omega / link.material.wave_speed
        w2, a = omega**2, link.E / (link.k * link.G)
        coeffs = [
            link.EI,
            w2 * link.rhoI * (1.0 + a),
            w2 * (w2 * link.rho * link.rhoI / (link.k * link.G) - link.rhoS),
        ]
        roots = np.sort(np.roots(coeffs).real)
        lam2 = math.sqrt(-roots[0])
        assert kt == pytest.approx(max(lam2, axial), rel=DISPERSION_TOL)
        alpha = (w2 * link.rhoS / link.EI) ** 0.25
        assert ke == pytest.approx(max(alpha, axial), rel=DISPERSION_TOL)
        # shear and rotary inertia only raise the wavenumber
        assert kt >= ke * (1.0 - DISPERSION_TOL)


def test_axial_wavenumber_takes_over_above_c_over_r():
    """alpha^2 = omega / (c r) (r = sqrt(I / S)) falls below omega / c when omega > c / r."""
    arm = load_case(CASES / "cantilever_thick.toml")
    link = arm.links[0]
    r = math.sqrt(link.second_moment / link.area)
    omega = 4.0 * link.material.wave_speed / r
    k = em.link_wavenumbers(arm, theory="euler-bernoulli", omega=omega)
    assert k[0] == pytest.approx(omega / link.material.wave_speed, rel=1e-15)
