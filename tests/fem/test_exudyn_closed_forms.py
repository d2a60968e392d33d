"""The exudyn models against closed forms: cantilevers, tip bodies, bars, shoulder springs.

Reference values are computed here from frequency equations written out in full:

- Euler-Bernoulli cantilever: 1 + cos b cosh b = 0, f = b^2 / (2 pi L^2) sqrt(E I / (rho S))
  (docs/FORMULATION.md, "Reference values worth knowing"), roots checked against the table
  b = 1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910.
- Clamped-free bar: f = (2m - 1) c / (4 L), c = sqrt(E / rho); with a tip mass M the axial
  frequencies solve a tan a = rho S L / M, a = omega L / c (U = sin(omega x / c) with
  E S U'(L) = omega^2 M U(L)).
- Euler-Bernoulli cantilever with a tip body M, J (Blevins, Formulas for Natural Frequency and
  Mode Shape, Table 8-1, case 4):
      1 + cos b cosh b + b (M/m)(cos b sinh b - sin b cosh b)
        - b^3 (J/(m L^2))(cosh b sin b + sinh b cos b) + b^4 (M J/(m^2 L^2))(1 - cos b cosh b) = 0,
  m = rho S L. The sign of the last term is "+": the 4 x 4 determinant below has exactly
  these roots (test_tip_body_equation_matches_its_determinant); with "-" the roots differ.
- Timoshenko cantilever (with a root spring and a tip body): the 4 x 4 determinant of the
  boundary conditions of FORMULATION.md on its general solution below the cut-off, in a
  bounded basis (cos, sin and exponentials decaying from each end).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from fem import exudyn_model as em
from flexmodes.cases import load_case
from flexmodes.model import Joint, Link, Manipulator

CASES = Path(__file__).resolve().parents[2] / "cases"

#: The issue's requirement for the default mesh: the first 10 frequencies within 1e-5.
DEFAULT_MESH_TOL = 1e-5
#: Roots of the frequency equations are found by brentq to this relative accuracy.
ROOT_XTOL = 1e-14
#: Table values of the cantilever roots are given to 10 decimals.
TABLE_TOL = 1e-10
#: The joint-spring checks run at the default mesh and are held to the requirement.
SPRING_TOL = DEFAULT_MESH_TOL

#: Axial frequency error at 32 elements: O(h^4), measured 4e-9 (quadratic GE2D), 1e-12 (cubic
#: ANCF).
AXIAL_32_TOL = 1e-8
#: Energy shares of the slender cantilever at theta = 0 separate exactly (axial coordinates do
#: not couple to transverse ones); what is left is rounding of the quadratic forms, whose
#: entries are up to E S / (E I / L^2) = 1e5 times the bending ones (measured 5e-12).
SHARE_TOL = 1e-10

#: Frequency convergence order of both elements, and the margin of the fitted slopes (over a
#: factor 8 in h that starts pre-asymptotic for mode 3).
EXPECTED_ORDER = 4.0
ORDER_MARGIN = 0.25

BETA_TABLE = (1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910)


# --------------------------------------------------------------------------------------------
# Frequency equations
# --------------------------------------------------------------------------------------------


def _roots(f, upper: float, samples: int = 3000) -> np.ndarray:
    """All sign changes of ``f`` on (0, upper], refined by brentq (the roots of these
    equations are simple and far more than upper / samples apart)."""
    grid = np.linspace(upper / samples, upper, samples)
    values = np.array([f(w) for w in grid])
    idx = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))
    return np.array([brentq(f, grid[i], grid[i + 1], xtol=1e-300, rtol=ROOT_XTOL) for i in idx])


def _eb_det(omega: float, link: Link, k_root: float | None, mass: float, inertia: float):
    """Euler-Bernoulli cantilever: V = A1 sin + A2 cos + A3 e^{-a x} + A4 e^{a (x - L)}."""
    L, EI = link.length, link.EI
    a = (omega**2 * link.rhoS / EI) ** 0.25
    w2 = omega**2

    def basis(x: float) -> tuple[np.ndarray, ...]:
        s, c = math.sin(a * x), math.cos(a * x)
        if a * L > 1.0:  # exponentials decaying from each end stay bounded
            e1, e2 = math.exp(-a * x), math.exp(a * (x - L))
            v = np.array([s, c, e1, e2])
            v1 = a * np.array([c, -s, -e1, e2])
            v2 = a**2 * np.array([-s, -c, e1, e2])
            v3 = a**3 * np.array([-c, s, -e1, e2])
        else:  # (cosh, sinh) = positive combination of them, without their near-dependence
            ch, sh = math.cosh(a * x), math.sinh(a * x)
            v = np.array([s, c, ch, sh])
            v1 = a * np.array([c, -s, sh, ch])
            v2 = a**2 * np.array([-s, -c, ch, sh])
            v3 = a**3 * np.array([-c, s, sh, ch])
        return v, v1, v2, v3

    v0, v10, v20, _ = basis(0.0)
    vl, v1l, v2l, v3l = basis(L)
    root = v10 if k_root is None else (EI * v20 - k_root * v10) / max(EI * a, k_root)
    rows = [
        v0,
        root / a,
        (EI * v2l - w2 * inertia * v1l) / (EI * a**2),  # M(L) - omega^2 J Psi(L) = 0
        (-EI * v3l - w2 * mass * vl) / (EI * a**3),  # T(L) - omega^2 M V(L) = 0
    ]
    return np.linalg.det(np.array(rows))


def _timoshenko_det(omega: float, link: Link, k_root: float | None, mass: float, inertia: float):
    """Timoshenko cantilever below the cut-off, FORMULATION.md's general solution with
    V = A1 cos(l2 x) + A2 sin(l2 x) + A3 e^{-l1 x} + A4 e^{l1 (x - L)}."""
    L, EI, kGS = link.length, link.EI, link.kGS
    rhoS, rhoI = link.rhoS, link.rhoI
    w2 = omega**2
    ratio = link.E / (link.k * link.G)
    disc = w2**2 * rhoI**2 * (1 - ratio) ** 2 + 4 * w2 * rhoS * EI
    l1 = math.sqrt((-w2 * rhoI * (1 + ratio) + math.sqrt(disc)) / (2 * EI))
    l2 = math.sqrt((w2 * rhoI * (1 + ratio) + math.sqrt(disc)) / (2 * EI))
    g = w2 * rhoS / kGS  # Psi' = V'' + g V
    t1, t2 = (l1**2 + g) / l1, (l2**2 - g) / l2

    def basis(x: float) -> tuple[np.ndarray, ...]:
        c, s = math.cos(l2 * x), math.sin(l2 * x)
        trig = [c, s], [-l2 * s, l2 * c], [-t2 * s, t2 * c], [-t2 * l2 * c, -t2 * l2 * s]
        if l1 * L > 1.0:  # exponentials decaying from each end stay bounded
            e1, e2 = math.exp(-l1 * x), math.exp(l1 * (x - L))
            hyp = [e1, e2], [-l1 * e1, l1 * e2], [-t1 * e1, t1 * e2], [t1 * l1 * e1, t1 * l1 * e2]
        else:  # (cosh, sinh / t1): the same span, bounded as l1 -> 0 near the cut-off
            ch, sh = math.cosh(l1 * x), math.sinh(l1 * x)
            hyp = [ch, sh / t1], [l1 * sh, l1 * ch / t1], [t1 * sh, ch], [t1 * l1 * ch, l1 * sh]
        return tuple(np.array(t + h) for t, h in zip(trig, hyp, strict=True))

    v0, _, psi0, psi10 = basis(0.0)
    vl, v1l, psil, psi1l = basis(L)
    root = psi0 if k_root is None else (EI * psi10 - k_root * psi0) / max(EI * l2, k_root)
    rows = [
        v0,
        root,
        (EI * psi1l - w2 * inertia * psil) / (EI * l2),  # M(L) - omega^2 J Psi(L) = 0
        (kGS * (v1l - psil) - w2 * mass * vl) / (kGS * l2),  # T(L) - omega^2 M V(L) = 0
    ]
    return np.linalg.det(np.array(rows))


def _axial(link: Link, mass: float, upper: float) -> np.ndarray:
    """Clamped-free bar, with a tip mass: a tan a = rho S L / M (a = omega L / c)."""
    c = link.material.wave_speed
    n = int(upper * link.length / (math.pi * c)) + 2
    if mass == 0.0:
        return (2 * np.arange(1, n + 1) - 1) * math.pi * c / (2 * link.length)
    ratio = link.mass / mass
    # one root of a tan a = ratio in each (j pi, j pi + pi/2)
    f = lambda a: a * math.sin(a) - ratio * math.cos(a)  # noqa: E731
    a = [brentq(f, j * math.pi, j * math.pi + math.pi / 2, rtol=ROOT_XTOL) for j in range(n)]
    return np.array(a) * c / link.length


def cantilever_hz(
    link: Link,
    theory: str,
    count: int,
    *,
    k_root: float | None = None,
    upper_hz: float,
) -> np.ndarray:
    """The ``count`` lowest frequencies (bending and axial) of a clamped (or root-sprung)
    link with its tip body, Hz."""
    det = _timoshenko_det if theory == "timoshenko" else _eb_det
    upper = 2 * math.pi * upper_hz
    if theory == "timoshenko":  # the determinant is written for the regime below the cut-off
        upper = min(upper, link.cutoff_omega * (1.0 - 1e-9))
    mass, inertia = link.tip_mass, link.tip_inertia
    bending = _roots(lambda w: det(w, link, k_root, mass, inertia), upper)
    axial = _axial(link, mass, upper)
    omega = np.sort(np.concatenate([bending, axial[axial <= upper]]))
    assert len(omega) >= count, "raise upper_hz"
    if theory == "timoshenko":
        assert omega[count - 1] < link.cutoff_omega, "the determinant holds below the cut-off"
    return omega[:count] / (2 * math.pi)


def _single(link: Link, stiffness: float | None = None, angle: float = 0.0) -> Manipulator:
    return Manipulator(name="one link", links=(link,), joints=(Joint(angle, stiffness),))


# --------------------------------------------------------------------------------------------
# Checks of the references themselves
# --------------------------------------------------------------------------------------------


def test_cantilever_roots_match_the_table():
    roots = _roots(lambda b: 1 + math.cos(b) * math.cosh(b), 15.0)
    assert np.allclose(roots, BETA_TABLE, rtol=0, atol=TABLE_TOL)
    link = load_case(CASES / "cantilever_slender.toml").links[0]
    f = cantilever_hz(replace(link), "euler-bernoulli", 4, upper_hz=400.0)
    scale = math.sqrt(link.EI / link.rhoS) / (2 * math.pi * link.length**2)
    assert np.allclose(f, np.array(BETA_TABLE[:4]) ** 2 * scale, rtol=TABLE_TOL)


def test_tip_body_equation_matches_its_determinant():
    link = load_case(CASES / "cantilever_tip_mass.toml").links[0]
    m, L, M, J = link.mass, link.length, link.tip_mass, link.tip_inertia

    def blevins(b: float, sign: float) -> float:
        c, ch, s, sh = math.cos(b), math.cosh(b), math.sin(b), math.sinh(b)
        return (
            1
            + c * ch
            + b * (M / m) * (c * sh - s * ch)
            - b**3 * (J / (m * L**2)) * (ch * s + sh * c)
            + sign * b**4 * (M * J / (m**2 * L**2)) * (1 - c * ch)
        )

    to_hz = math.sqrt(link.EI / link.rhoS) / (2 * math.pi * L**2)
    plus = _roots(lambda b: blevins(b, +1.0), 12.0) ** 2 * to_hz
    minus = _roots(lambda b: blevins(b, -1.0), 12.0) ** 2 * to_hz
    det = _roots(lambda w: _eb_det(w, link, None, M, J), 2 * math.pi * plus[-1] * 1.01)
    assert len(plus) >= 4
    assert np.allclose(det / (2 * math.pi), plus, rtol=1e-12)
    assert np.abs(minus[:3] / plus[:3] - 1).max() > 1e-3


# --------------------------------------------------------------------------------------------
# The exudyn models at the default mesh
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
@pytest.mark.parametrize(
    "case", ["cantilever_slender.toml", "cantilever_thick.toml", "cantilever_tip_mass.toml"]
)
def test_cantilever_cases_at_the_default_mesh(case, theory):
    manipulator = load_case(CASES / case)
    result = em.solve(manipulator, theory=theory, modes=10)
    exact = cantilever_hz(
        manipulator.links[0], theory, 10, upper_hz=1.2 * result.frequencies_hz[-1]
    )
    error = np.abs(result.frequencies_hz / exact - 1.0)
    assert error.max() < DEFAULT_MESH_TOL, error


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
def test_axial_modes_are_the_bar_frequencies(theory):
    """The slender cantilever's 8th mode is its first axial one, (2m - 1) c / (4 L), m = 1,
    with an axial strain-energy share of 1; the bending modes have none."""
    manipulator = load_case(CASES / "cantilever_slender.toml")
    link = manipulator.links[0]
    result = em.solve(manipulator, theory=theory, modes=10, elements=32)
    bar = link.material.wave_speed / (4 * link.length)
    axial = np.flatnonzero(result.axial_energy_fraction > 0.5)
    assert axial.tolist() == [7]
    assert result.frequencies_hz[7] == pytest.approx(bar, rel=AXIAL_32_TOL)
    fraction = np.delete(result.axial_energy_fraction, 7)
    assert result.axial_energy_fraction[7] == pytest.approx(1.0, abs=SHARE_TOL)
    assert np.all(fraction < SHARE_TOL)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
@pytest.mark.parametrize("stiffness", [1e2, 1e4, 1e6, 1e8, 1e11])
def test_shoulder_spring(theory, stiffness):
    """A root spring k_T: E I Psi'(0) = k_T Psi(0), at an angle theta_1 = 30 deg."""
    link = load_case(CASES / "cantilever_tip_mass.toml").links[0]
    manipulator = _single(link, stiffness=stiffness, angle=30.0)
    result = em.solve(manipulator, theory=theory, modes=10)
    exact = cantilever_hz(
        link, theory, 10, k_root=stiffness, upper_hz=1.2 * result.frequencies_hz[-1]
    )
    assert np.allclose(result.frequencies_hz, exact, rtol=SPRING_TOL, atol=0)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
def test_pinned_shoulder_gives_an_exact_zero(theory):
    link = load_case(CASES / "cantilever_tip_mass.toml").links[0]
    result = em.solve(_single(link, stiffness=0.0), theory=theory, modes=4, elements=16)
    assert result.frequencies_hz[0] == 0.0
    assert result.frequencies_hz[1] > 1.0
    assert math.isnan(result.axial_energy_fraction[0])


# --------------------------------------------------------------------------------------------
# Convergence rates
# --------------------------------------------------------------------------------------------


def _slopes(case: str, theory: str, meshes: tuple[int, ...], modes: slice) -> np.ndarray:
    manipulator = load_case(CASES / case)
    link = manipulator.links[0]
    count = modes.stop
    f = np.array(
        [
            em.solve(manipulator, theory=theory, modes=count, elements=n).frequencies_hz
            for n in meshes
        ]
    )
    exact = cantilever_hz(link, theory, count, upper_hz=1.2 * f[-1, -1])
    error = np.abs(f / exact - 1.0)[:, modes]
    h = link.length / np.array(meshes)
    return np.array([np.polyfit(np.log(h), np.log(e), 1)[0] for e in error.T])


@pytest.mark.parametrize(
    ("case", "theory"),
    [
        ("cantilever_slender.toml", "euler-bernoulli"),
        ("cantilever_slender.toml", "timoshenko"),
        ("cantilever_thick.toml", "timoshenko"),
    ],
)
def test_convergence_rate(case, theory):
    """Both elements converge as h^4 in frequency: the cubic Hermite cable (the classic
    O(h^{2(p-1)}) = h^4 of cubic bending elements) and the quadratic geometrically exact beam
    with reduced shear integration (2p = 4 for its quadratic displacement and rotation).
    Measured slopes 3.87 to 4.05 (modes 1-3, 4 to 32 elements; the thick beam from 2)."""
    meshes = (2, 4, 8, 16) if case == "cantilever_thick.toml" else (4, 8, 16, 32)
    slopes = _slopes(case, theory, meshes, slice(0, 3))
    assert np.all(np.abs(slopes - EXPECTED_ORDER) < ORDER_MARGIN), slopes
