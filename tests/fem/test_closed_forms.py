"""fem frequencies and shapes against closed-form solutions of single cantilevers.

Every reference below is a frequency equation written out here and solved with
``scipy.optimize.brentq`` (never the project's exact solver, which fem must stay independent
of). Straight single links decouple axial and bending motion, so the first ten natural
frequencies are the sorted union of the bending roots and the axial ones.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

import fem
from flexmodes.cases import load_case
from flexmodes.model import Link, Manipulator

CASES = Path(__file__).resolve().parents[2] / "cases"

#: fem's default mesh is chosen for each request to give its frequencies to 1e-6 (fem.modal,
#: tests/fem/test_default_mesh.py); closed forms are checked to that accuracy.
DEFAULT_MESH_TOL = 1e-6

#: Roots printed to 11 significant digits in docs/FORMULATION.md: b^2 carries ~1e-10.
PRINTED_ROOT_TOL = 1e-9

#: brentq to xtol 1e-14 on b ~ 1..30: the root itself is good to ~1e-14 relative.
ROOT_XTOL = 1e-14


def _roots(f, lo: float, hi: float, n: int | None, samples: int = 20001) -> np.ndarray:
    """The first ``n`` (all if None) sign changes of ``f`` on [lo, hi], refined by brentq."""
    x = np.linspace(lo, hi, samples)
    y = np.array([f(v) for v in x])
    idx = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    roots = [brentq(f, x[i], x[i + 1], xtol=ROOT_XTOL) for i in idx[:n]]
    assert n is None or len(roots) == n, f"found {len(roots)} roots of {n} on [{lo}, {hi}]"
    return np.array(roots)


def _bending_hz(link: Link, b: np.ndarray) -> np.ndarray:
    """f = b^2 / (2 pi L^2) sqrt(E I / (rho S))."""
    return b**2 / (2 * math.pi * link.length**2) * math.sqrt(link.EI / link.rhoS)


def _clamped_free_bar_hz(link: Link, n: int) -> np.ndarray:
    """f = (2m - 1) c / (4 L), m = 1..n (docs/FORMULATION.md)."""
    return (2 * np.arange(1, n + 1) - 1) * link.material.wave_speed / (4 * link.length)


def _first(values: np.ndarray, n: int = 10) -> np.ndarray:
    return np.sort(values)[:n]


@pytest.fixture(scope="module")
def slender() -> Manipulator:
    return load_case(CASES / "cantilever_slender.toml")


def test_euler_bernoulli_cantilever_roots_and_bar(slender):
    """1 + cos b cosh b = 0 and f = (2m - 1) c / (4L), both in the first ten modes."""
    link = slender.links[0]
    b = _roots(lambda x: 1 + math.cos(x) * math.cosh(x), 0.5, 33.0, 10)
    printed = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910])
    assert np.allclose(b[:5], printed, rtol=PRINTED_ROOT_TOL, atol=0)
    exact = _first(np.concatenate([_bending_hz(link, b), _clamped_free_bar_hz(link, 3)]))
    res = fem.solve(slender, theory="euler-bernoulli", modes=10)
    assert np.all(np.abs(res.frequencies_hz / exact - 1) < DEFAULT_MESH_TOL)
    # The axial modes are the ones whose strain energy is axial.
    axial = np.isin(np.round(exact, 6), np.round(_clamped_free_bar_hz(link, 3), 6))
    assert np.all(res.axial_energy_fraction[axial] > 1 - 1e-9)
    assert np.all(res.axial_energy_fraction[~axial] < 1e-9)


def test_euler_bernoulli_cantilever_mode_shapes(slender):
    """V = cosh - cos - s (sinh - sin), s = (cosh b + cos b) / (sinh b + sin b), at the stations."""
    link = slender.links[0]
    res = fem.solve(slender, theory="inextensible", modes=4)
    b = _roots(lambda x: 1 + math.cos(x) * math.cosh(x), 0.5, 12.0, 4)
    xi = np.linspace(0.0, 1.0, 21)
    for k in range(4):
        bk = b[k]
        s = (math.cosh(bk) + math.cos(bk)) / (math.sinh(bk) + math.sin(bk))
        v = np.cosh(bk * xi) - np.cos(bk * xi) - s * (np.sinh(bk * xi) - np.sin(bk * xi))
        v = v / np.abs(v).max() * np.sign(v[np.abs(v).argmax()])
        assert np.allclose(res.shapes[k, :, 0], 0.0, atol=1e-12)  # straight link along X0
        assert np.abs(res.shapes[k, :, 1] - v).max() < DEFAULT_MESH_TOL
    assert link.length == pytest.approx(res.points[-1, 0])


def _timoshenko_cantilever_det(link: Link, omega: float) -> float:
    """Frequency function of the clamped-free Timoshenko beam, valid below and above cut-off.

    The field equations of docs/FORMULATION.md as a first-order system in
    y = (V, Psi, M, T), M = E I Psi', T = k G S (V' - Psi):
    V' = Psi + T / (k G S), Psi' = M / (E I), M' = -T - omega^2 rho I Psi, T' = -omega^2 rho S V.
    With y(0) = (0, 0, M0, T0) (clamped), the free end M(L) = T(L) = 0 asks for
    det(Phi[2:4, 2:4]) = 0, Phi = exp(A L) the exact transfer matrix (scipy.linalg.expm).
    """
    w2 = omega * omega
    a = np.array(
        [
            [0.0, 1.0, 0.0, 1.0 / link.kGS],
            [0.0, 0.0, 1.0 / link.EI, 0.0],
            [0.0, -w2 * link.rhoI, 0.0, -1.0],
            [-w2 * link.rhoS, 0.0, 0.0, 0.0],
        ]
    )
    phi = expm(a * link.length)
    return float(np.linalg.det(phi[2:4, 2:4]))


def test_timoshenko_cantilever_frequency_equation():
    """Thick cantilever (L/h = 5): Timoshenko bending roots and bar modes."""
    man = load_case(CASES / "cantilever_thick.toml")
    link = man.links[0]
    res = fem.solve(man, theory="timoshenko", modes=10)
    top = 2 * math.pi * res.frequencies_hz[-1] * 1.3
    assert top > link.cutoff_omega  # the modes reach past the cut-off: both regimes checked
    omega = _roots(lambda w: _timoshenko_cantilever_det(link, w), 1.0, top, None, samples=40001)
    bending = omega / (2 * math.pi)
    exact = _first(np.concatenate([bending, _clamped_free_bar_hz(link, 10)]))
    assert np.all(np.abs(res.frequencies_hz / exact - 1) < DEFAULT_MESH_TOL)
    # Shear and rotary inertia lower the frequencies: several per cent below Euler-Bernoulli.
    eb = fem.solve(man, theory="euler-bernoulli", modes=10).frequencies_hz
    assert np.all(res.frequencies_hz <= eb * (1 + 1e-12))
    assert (eb[3] - res.frequencies_hz[3]) / eb[3] > 0.05


def _tip_body_closed_form(b: float, mu: float, j: float) -> float:
    """Cantilever with a tip mass and rotary inertia; mu = M / m, j = J / (m L^2), m = rho S L.

    1 + cos b cosh b + b mu (cos b sinh b - sin b cosh b) - b^3 j (cosh b sin b + sinh b cos b)
      + b^4 mu j (1 - cos b cosh b) = 0
    (the form of Blevins, Formulas for Natural Frequency and Mode Shape, 1979, Table 8-1, as
    cited in cases/cantilever_tip_mass.toml). Note the sign of the last term: the case file's
    comment writes it with a minus; the derivation below from the boundary conditions gives a
    plus (its determinant is exactly twice this function), and so does the fem model.
    """
    c, s, ch, sh = math.cos(b), math.sin(b), math.cosh(b), math.sinh(b)
    return (
        1
        + c * ch
        + b * mu * (c * sh - s * ch)
        - b**3 * j * (ch * s + sh * c)
        + b**4 * mu * j * (1 - c * ch)
    )


def _tip_body_determinant(b: float, mu: float, j: float) -> float:
    """The same problem from its boundary conditions (the derivation of the closed form).

    V = A (sin - sinh)(b xi) + B (cos - cosh)(b xi) meets V(0) = V'(0) = 0. At x = L:
    E I V'' = omega^2 J V' and -E I V''' = omega^2 M V with omega^2 = (b / L)^4 E I / (rho S)
    give, divided by (b / L)^2 and (b / L)^3:
      A (-s - sh) + B (-c - ch) - b^3 j [A (c - ch) - B (s + sh)] = 0
      A (c + ch) - B (s - sh) - b mu [A (s - sh) + B (c - ch)] = 0.
    """
    c, s, ch, sh = math.cos(b), math.sin(b), math.cosh(b), math.sinh(b)
    r1 = (-s - sh - b**3 * j * (c - ch), -c - ch + b**3 * j * (s + sh))
    r2 = (c + ch - b * mu * (s - sh), -(s - sh) - b * mu * (c - ch))
    return r1[0] * r2[1] - r1[1] * r2[0]


def test_tip_body_frequency_equation_is_the_boundary_value_problem():
    """The 2 x 2 determinant of the boundary conditions is exactly twice the closed form."""
    rng = np.random.default_rng(3)
    for b, mu, j in rng.uniform((0.5, 0.0, 0.0), (12.0, 3.0, 0.5), size=(50, 3)):
        derived = _tip_body_determinant(b, mu, j)
        assert derived == pytest.approx(2.0 * _tip_body_closed_form(b, mu, j), rel=1e-9)
    # With M = J = 0 it is the bare cantilever's 1 + cos b cosh b.
    assert _tip_body_closed_form(1.8751040687, 0.0, 0.0) == pytest.approx(0.0, abs=1e-8)


def test_cantilever_with_tip_mass_and_inertia():
    """Bending: the closed form above; axial: (k L) tan(k L) = m / M (E S U'(L) = omega^2 M U(L)
    with U = sin(k x))."""
    man = load_case(CASES / "cantilever_tip_mass.toml")
    link = man.links[0]
    m = link.mass
    mu, j = link.tip_mass / m, link.tip_inertia / (m * link.length**2)
    b = _roots(lambda x: _tip_body_closed_form(x, mu, j), 0.3, 40.0, 10)
    ratio = m / link.tip_mass
    kl = _roots(lambda x: x * math.tan(x) - ratio, 1e-3, 3 * math.pi, None, samples=200001)
    kl = kl[np.abs(kl * np.tan(kl) - ratio) < 1e-6]  # keep the roots, not the poles of tan
    axial = kl * link.material.wave_speed / (2 * math.pi * link.length)
    exact = _first(np.concatenate([_bending_hz(link, b), axial]))
    res = fem.solve(man, theory="euler-bernoulli", modes=10)
    assert np.all(np.abs(res.frequencies_hz / exact - 1) < DEFAULT_MESH_TOL)


def test_pinned_free_beam_has_a_zero_mode_and_tan_equals_tanh(slender):
    """k_T = 0 at the shoulder: one rigid mode at exactly 0.0 Hz, then tan b = tanh b
    (Blevins 1979, Table 8-1, pinned-free) and the clamped-free bar (u = v = 0 at the pin)."""
    pinned = slender.with_joint_stiffness(1, 0.0)
    link = pinned.links[0]
    res = fem.solve(pinned, theory="euler-bernoulli", modes=10)
    assert res.frequencies_hz[0] == 0.0
    assert math.isnan(res.axial_energy_fraction[0])
    b = _roots(lambda x: math.tan(x) - math.tanh(x), 2.0, 31.0, None, samples=100001)
    b = b[np.abs(np.tan(b) - np.tanh(b)) < 1e-6]  # keep the roots, not the poles of tan
    exact = _first(np.concatenate([_bending_hz(link, b), _clamped_free_bar_hz(link, 3)]), 9)
    assert np.all(np.abs(res.frequencies_hz[1:] / exact - 1) < DEFAULT_MESH_TOL)
