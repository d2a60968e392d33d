"""The exact methods against closed forms and limits of the mechanics.

Every reference is written out here and solved independently of the method under test (its
roots found by a sign scan and scipy.optimize.brentq on the closed form itself). The tests
go through ``analytic.solve`` / ``analytic.natural_modes`` and are parametrised over
:data:`METHODS_UNDER_TEST`, so that another exact method joins them by being added there.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import analytic
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case

METHODS_UNDER_TEST = ("paper", "dynamic-stiffness")

CASES = Path(__file__).resolve().parents[2] / "cases"

#: Relative agreement with a closed form whose roots are computed here to ~1e-15: both sides
#: are refined to a few ulps; 1e-11 leaves room for the conditioning of the higher modes.
CLOSED_FORM_RTOL = 1e-11
#: The cantilever roots quoted in docs/FORMULATION.md carry 11 significant digits.
QUOTED_RTOL = 1e-9
#: Two computations of the same structure by two routes (one link against two collinear
#: halves, a posture against its mirror image): equal up to rounding in the matrices.
SAME_STRUCTURE_RTOL = 1e-10
#: A mode whose strain energy is more than half axial is an axial mode.
AXIAL_SHARE = 0.5

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)


def _scan_roots(f, lo: float, hi: float, count: int, points: int) -> np.ndarray:
    """The first ``count`` sign-change roots of f on [lo, hi] (a grid of ``points``)."""
    x = np.linspace(lo, hi, points)
    y = np.array([f(v) for v in x])
    idx = np.flatnonzero(np.sign(y[1:]) * np.sign(y[:-1]) < 0)
    roots = [brentq(f, x[i], x[i + 1], xtol=1e-300, rtol=1e-15, maxiter=200) for i in idx]
    assert len(roots) >= count, f"closed form scan found {len(roots)} roots, wanted {count}"
    return np.array(roots[:count])


def _cantilever(slenderness: float, length: float = 1.0, **link) -> Manipulator:
    h = length / slenderness
    section = Rectangle(width=0.5 * h, thickness=h)
    return Manipulator(
        name=f"cantilever L/h={slenderness:g}",
        links=(Link(length=length, material=STEEL, section=section, **link),),
        joints=(Joint(),),
    )


def _split(result) -> tuple[np.ndarray, np.ndarray]:
    """Bending and axial circular frequencies of a result, by strain-energy share."""
    w = 2.0 * math.pi * result.frequencies_hz
    axial = result.axial_energy_fraction > AXIAL_SHARE
    return w[~axial], w[axial]


def _beta_to_omega(link: Link, beta: np.ndarray) -> np.ndarray:
    """Euler-Bernoulli: omega = beta^2 / L^2 sqrt(E I / (rho S)), beta = alpha L."""
    return beta**2 / link.length**2 * math.sqrt(link.EI / link.rhoS)


def _cantilever_beta(count: int) -> np.ndarray:
    """Roots of 1 + cos b cosh b = 0, as cos b + 1 / cosh b = 0 (no overflow)."""
    return _scan_roots(
        lambda b: math.cos(b) + 1.0 / math.cosh(b), 0.5, (count + 1) * math.pi, count, 40 * count
    )


# --------------------------------------------------------------------------------------------
# Euler-Bernoulli cantilever and clamped-free bar
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("theory", ["euler-bernoulli", "inextensible"])
def test_euler_bernoulli_cantilever(method: str, theory: str) -> None:
    """Bending: roots b of 1 + cos b cosh b = 0, f = b^2 / (2 pi L^2) sqrt(EI / (rho S))
    (docs/FORMULATION.md; Blevins, Formulas for Natural Frequency and Mode Shape, Table 8-1)."""
    case = load_case(CASES / "cantilever_slender.toml")
    result = analytic.solve(case, theory=theory, modes=14, method=method)
    bending, _ = _split(result)
    link = case.links[0]
    quoted = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910])
    np.testing.assert_allclose(bending[:5], _beta_to_omega(link, quoted), rtol=QUOTED_RTOL)
    beta = _cantilever_beta(12)
    np.testing.assert_allclose(bending[:12], _beta_to_omega(link, beta), rtol=CLOSED_FORM_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("theory", ["euler-bernoulli", "timoshenko"])
def test_clamped_free_bar(method: str, theory: str) -> None:
    """Axial: f = (2m - 1) c / (4 L), c = sqrt(E / rho) (docs/FORMULATION.md)."""
    case = load_case(CASES / "cantilever_thick.toml")
    result = analytic.solve(case, theory=theory, modes=16, method=method)
    _, axial = _split(result)
    link = case.links[0]
    m = np.arange(1, axial.size + 1)
    expected = 2 * math.pi * (2 * m - 1) * link.material.wave_speed / (4 * link.length)
    assert axial.size >= 3
    np.testing.assert_allclose(axial, expected, rtol=CLOSED_FORM_RTOL)


# --------------------------------------------------------------------------------------------
# Tip mass and tip inertia
# --------------------------------------------------------------------------------------------


def _tip_body_equation(mu: float, j: float):
    """Euler-Bernoulli cantilever with a tip body, mu = M / m, j = J / (m L^2), m = rho S L.

    With V = A (cosh - cos) + B (sinh - sin) (clamped at x = 0; arguments b x / L) and, at
    x = L, the shear balance E I V''' = -omega^2 M V and the moment balance
    E I V'' = omega^2 J V' (the end conditions of docs/FORMULATION.md with T = -E I V''',
    M = E I V'', Psi = V'), the 2 x 2 determinant of the two conditions expands to

        1 + cos b cosh b + b mu (cos b sinh b - sin b cosh b)
          - b^3 j (cosh b sin b + sinh b cos b) + b^4 mu j (1 - cos b cosh b) = 0.

    Each term is the Blevins form (Formulas for Natural Frequency and Mode Shape, Table 8-1:
    tip mass alone, tip inertia alone); the coupled term has a plus sign (the form in the
    case file's comment, with a minus, has other roots when both M and J are present); its
    large-body limit 1 - cos b cosh b = 0 is the clamped-clamped beam. The roots are checked
    against the determinant itself in test_tip_body_equation_is_its_determinant. Divided by
    cosh b to stay finite.
    """

    def f(b: float) -> float:
        c, s = math.cos(b), math.sin(b)
        t, sech = math.tanh(b), 1.0 / math.cosh(b)
        return sech + c + b * mu * (c * t - s) - b**3 * j * (s + t * c) + b**4 * mu * j * (sech - c)

    return f


def _tip_body_determinant(mu: float, j: float):
    """The same frequency equation as the 2 x 2 determinant of the end conditions."""

    def f(b: float) -> float:
        ch, sh, c, s = math.cosh(b), math.sinh(b), math.cos(b), math.sin(b)
        # V and its derivatives (times L^k / b^k) at x = L for the two clamped functions
        v = (ch - c, sh - s)
        v1 = (sh + s, ch - c)
        v2 = (ch + c, sh + s)
        v3 = (sh - s, ch + c)
        # E I V''' + omega^2 M V = 0 and E I V'' - omega^2 J V' = 0, over E I b^3 / L^3
        shear = [v3[k] + b * mu * v[k] for k in range(2)]
        moment = [v2[k] - b**3 * j * v1[k] for k in range(2)]
        return (shear[0] * moment[1] - shear[1] * moment[0]) / (2.0 * ch * ch)

    return f


def test_tip_body_equation_is_its_determinant() -> None:
    """The closed form used below equals the end-condition determinant (up to a positive
    factor), so its roots are the same."""
    # the determinant written with cosh and sinh cancels terms of size cosh(b)^2: at b ~ 14
    # about 1e-11 of relative accuracy is left in its roots
    algebra_rtol = 1e-9
    for mu, j in [(0.0, 0.0), (1.3, 0.0), (0.0, 0.07), (2.0, 0.05)]:
        closed = _scan_roots(_tip_body_equation(mu, j), 0.05, 20.0, 5, 4000)
        det = _scan_roots(_tip_body_determinant(mu, j), 0.05, 20.0, 5, 4000)
        np.testing.assert_allclose(closed, det, rtol=algebra_rtol)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("theory", ["euler-bernoulli", "inextensible"])
def test_cantilever_with_tip_mass_and_inertia(method: str, theory: str) -> None:
    """Bending roots of the tip-body equation above; axial roots of the clamped bar with a tip
    mass, kappa tan kappa = m / M (kappa = omega L / c; N(L) = omega^2 M U(L))."""
    case = load_case(CASES / "cantilever_tip_mass.toml")
    link = case.links[0]
    mu = link.tip_mass / link.mass
    j = link.tip_inertia / (link.mass * link.length**2)
    result = analytic.solve(case, theory=theory, modes=12, method=method)
    bending, axial = _split(result)
    beta = _scan_roots(_tip_body_equation(mu, j), 0.05, 12 * math.pi, bending.size, 6000)
    np.testing.assert_allclose(bending, _beta_to_omega(link, beta), rtol=CLOSED_FORM_RTOL)
    if theory == "euler-bernoulli":
        assert axial.size >= 1
        kappa = _scan_roots(
            lambda k: k * math.sin(k) - math.cos(k) / mu, 1e-6, 10 * math.pi, axial.size, 4000
        )
        expected = kappa * link.material.wave_speed / link.length
        np.testing.assert_allclose(axial, expected, rtol=CLOSED_FORM_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
def test_joint_body_on_a_vanishing_stub_is_a_tip_body(method: str) -> None:
    """A joint body (M, J) at the elbow of a two-link arm whose second link is a short, light
    stub: as the stub's length l goes to 0 the arm becomes the cantilever with that tip body,
    whose frequency equation is the one above; the stub's own mass and compliance are O(l),
    so the gap closes like l (log-log slope 1)."""
    link = Link(
        length=1.0,
        material=STEEL,
        section=Rectangle(width=0.02, thickness=0.01),
        tip_mass=0.9,
        tip_inertia=0.04,
    )
    mu = link.tip_mass / link.mass
    j = link.tip_inertia / (link.mass * link.length**2)
    beta = _scan_roots(_tip_body_equation(mu, j), 0.05, 6 * math.pi, 4, 4000)
    expected = _beta_to_omega(link, beta)
    stubs = np.array([1e-2, 1e-3, 1e-4])
    gap = []
    for stub in stubs:
        arm = Manipulator(
            name="stub",
            links=(link, Link(length=stub, material=STEEL, section=Rectangle(0.002, 0.01))),
            joints=(Joint(), Joint(angle_deg=30.0)),
        )
        w = analytic.natural_modes(arm, theory="inextensible", modes=4, method=method).omega
        gap.append(np.max(np.abs(w / expected - 1.0)))
    assert gap[-1] < 1e-4
    slope = np.polyfit(np.log(stubs), np.log(gap), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.1)


# --------------------------------------------------------------------------------------------
# Timoshenko cantilever
# --------------------------------------------------------------------------------------------


def _huang_cantilever(link: Link):
    """Frequency equation of the clamped-free Timoshenko beam (Huang 1961; Han, Benaroya &
    Wei 1999, eq. for the cantilever), in omega:

        2 + [b^2 (r^2 - s^2)^2 + 2] cosh(b alpha) cos(b beta)
          - b (r^2 + s^2) / sqrt(1 - b^2 r^2 s^2) sinh(b alpha) sin(b beta) = 0,

    b^2 = rho S L^4 omega^2 / (E I), r^2 = I / (S L^2), s^2 = E I / (k G S L^2),
    alpha, beta = sqrt((-+(r^2 + s^2) + sqrt((r^2 - s^2)^2 + 4 / b^2)) / 2).

    Above the cut-off b r s > 1, alpha^2 < 0 and 1 - b^2 r^2 s^2 < 0 together: with
    A = alpha^2 and the entire functions C(z) = cosh(sqrt z), S(z) = sinh(sqrt z) / sqrt z
    (cos and sin for z < 0), cosh(b alpha) = C(b^2 A) and sinh(b alpha) / sqrt(1 - b^2 r^2 s^2)
    = b S(b^2 A) sqrt(A / (1 - b^2 r^2 s^2)), where A / (1 - b^2 r^2 s^2) =
    2 / (b^2 (r^2 + s^2 + sqrt(...))) > 0: one expression below, at and above the cut-off.
    Below the cut-off it is divided by C = cosh(b alpha) to stay finite.
    """
    L = link.length
    r2 = link.second_moment / (link.area * L**2)
    s2 = link.EI / (link.kGS * L**2)

    def f(omega: float) -> float:
        b = math.sqrt(link.rhoS * omega**2 * L**4 / link.EI)
        root = math.sqrt((r2 - s2) ** 2 + 4.0 / b**2)
        a2 = 0.5 * (root - (r2 + s2))
        beta = math.sqrt(0.5 * (root + (r2 + s2)))
        z = b * b * a2
        ratio = 2.0 / (b * b * (r2 + s2 + root))
        if z > 0:
            # divided by C = cosh(a): 2 / C, 1, S / C = tanh(a) / a, all bounded
            a = math.sqrt(z)
            e = math.exp(-a)
            first, c_term, s_term = 2.0 * e / (1.0 + e * e) * 2.0, 1.0, math.tanh(a) / a
        else:
            a = math.sqrt(-z)
            first, c_term = 2.0, math.cos(a)
            s_term = math.sin(a) / a if a > 0 else 1.0
        return (
            first
            + (b * b * (r2 - s2) ** 2 + 2.0) * c_term * math.cos(b * beta)
            - b * (r2 + s2) * b * s_term * math.sqrt(ratio) * math.sin(b * beta)
        )

    return f


def _exact_cantilever_spectrum(link: Link, count: int) -> np.ndarray:
    """The lowest ``count`` frequencies of a Timoshenko cantilever with axial dynamics: Huang's
    bending roots and the bar's (2m - 1) pi c / (2 L), merged."""
    c = link.material.wave_speed
    w_axial = (2 * np.arange(1, count + 1) - 1) * math.pi * c / (2 * link.length)
    top = float(w_axial[-1])
    f = _huang_cantilever(link)
    # bending roots are about evenly spaced in sqrt(omega): scan uniformly there, with some
    # hundred points per root, and again twice as fine to check that none was missed
    points = 400 * count
    x = np.linspace(1e-3, 1.0, points) ** 2 * top
    y = np.array([f(v) for v in x])
    idx = np.flatnonzero(np.sign(y[1:]) * np.sign(y[:-1]) < 0)
    x2 = np.linspace(1e-3, 1.0, 2 * points) ** 2 * top
    y2 = np.array([f(v) for v in x2])
    assert np.sum(np.sign(y2[1:]) * np.sign(y2[:-1]) < 0) == idx.size
    bending = [brentq(f, x[i], x[i + 1], xtol=1e-300, rtol=1e-15) for i in idx]
    return np.sort(np.concatenate([bending, w_axial]))[:count]


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
def test_timoshenko_cantilever_below_and_above_cutoff(method: str) -> None:
    """The thick cantilever (L/h = 5): bending roots of Huang's equation, past the cut-off."""
    case = load_case(CASES / "cantilever_thick.toml")
    link = case.links[0]
    result = analytic.solve(case, theory="timoshenko", modes=30, method=method)
    bending, _ = _split(result)
    assert bending[-1] > link.cutoff_omega  # the second spectrum is reached
    f = _huang_cantilever(link)
    roots = _scan_roots(f, 1.0, 1.001 * bending[-1], bending.size, 60000)
    np.testing.assert_allclose(bending, roots, rtol=CLOSED_FORM_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("slenderness", [2.0, 2000.0])
def test_first_fifty_modes_at_extreme_slenderness(method: str, slenderness: float) -> None:
    """All of the first 50 modes, in order, none missed or repeated: L/h = 2 (most of them
    far above the cut-off, axial and bending interleaved) and L/h = 2000 (cosh/sinh of
    arguments up to ~150)."""
    case = _cantilever(slenderness)
    found = analytic.natural_modes(case, theory="timoshenko", modes=50, method=method)
    assert np.all(np.diff(found.omega) > 0)
    expected = _exact_cantilever_spectrum(case.links[0], 50)
    np.testing.assert_allclose(found.omega, expected, rtol=CLOSED_FORM_RTOL)


# --------------------------------------------------------------------------------------------
# Limits
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
def test_timoshenko_tends_to_euler_bernoulli_like_slenderness_squared(method: str) -> None:
    """Shear deformation and rotary inertia lower the first frequency by a relative amount
    proportional to (h / L)^2 (Timoshenko's correction; Han, Benaroya & Wei 1999, Sec. 6):
    the log-log slope of the difference against L/h is -2."""
    slender = np.array([10.0, 20.0, 40.0, 80.0, 160.0])
    diff = []
    for lh in slender:
        case = _cantilever(lh)
        t = analytic.natural_modes(case, theory="timoshenko", modes=1, method=method).omega[0]
        e = analytic.natural_modes(case, theory="euler-bernoulli", modes=1, method=method)
        diff.append((e.omega[0] - t) / e.omega[0])
    diff = np.array(diff)
    assert np.all(diff > 0)  # Timoshenko is always the lower
    slope = np.polyfit(np.log(slender), np.log(diff), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.02)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_straight_two_link_arm_is_one_link(method: str, theory: str) -> None:
    """Two collinear links of one section, a rigid joint and no joint body are one link of the
    total length (the joint conditions are then continuity of all six states)."""
    section = Rectangle(width=0.03, thickness=0.02)
    payload = {"tip_mass": 0.7, "tip_inertia": 3e-3}
    one = Manipulator(
        name="one",
        links=(Link(length=1.0, material=STEEL, section=section, **payload),),
        joints=(Joint(),),
    )
    two = Manipulator(
        name="two",
        links=(
            Link(length=0.37, material=STEEL, section=section),
            Link(length=0.63, material=STEEL, section=section, **payload),
        ),
        joints=(Joint(), Joint(angle_deg=0.0)),
    )
    a = analytic.natural_modes(one, theory=theory, modes=15, method=method)
    b = analytic.natural_modes(two, theory=theory, modes=15, method=method)
    np.testing.assert_allclose(b.omega, a.omega, rtol=SAME_STRUCTURE_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
def test_mirror_posture_and_base_angle(method: str) -> None:
    """theta -> -theta is the mirror image of the arm; theta_1 turns the whole arm: neither
    changes a natural frequency (the three-link arm of cases/, both postures)."""
    case = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    mirror = case.with_angles([-45.0, -90.0])
    turned = replace(case, joints=(replace(case.joints[0], angle_deg=33.0), *case.joints[1:]))
    for theory in ("timoshenko", "inextensible"):
        ref = analytic.natural_modes(case, theory=theory, modes=12, method=method).omega
        for other in (mirror, turned):
            got = analytic.natural_modes(other, theory=theory, modes=12, method=method).omega
            np.testing.assert_allclose(got, ref, rtol=SAME_STRUCTURE_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
def test_stiff_joint_tends_to_rigid(method: str) -> None:
    """An elastic elbow k_T adds a compliance 1 / k_T in series: the frequencies approach the
    rigid joint's like 1 / k_T (log-log slope -1)."""
    case = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    rigid = analytic.natural_modes(case, theory="timoshenko", modes=6, method=method).omega
    stiffness = np.array([1e8, 1e9, 1e10, 1e11])
    gap = []
    for k in stiffness:
        soft = case.with_joint_stiffness(2, float(k))
        w = analytic.natural_modes(soft, theory="timoshenko", modes=6, method=method).omega
        assert np.all(w < rigid)  # a spring only softens
        gap.append(np.max((rigid - w) / rigid))
    slope = np.polyfit(np.log(stiffness), np.log(gap), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.02)


def _pinned_free_beta(count: int) -> np.ndarray:
    """Roots of cos b sinh b - sin b cosh b = 0 (tan b = tanh b), b > 0."""
    return _scan_roots(
        lambda b: math.cos(b) * math.tanh(b) - math.sin(b),
        1.0,
        (count + 1) * math.pi,
        count,
        40 * count,
    )


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("theory", ["euler-bernoulli", "inextensible"])
def test_pinned_shoulder(method: str, theory: str) -> None:
    """k_T = 0 at the shoulder: a 0 Hz rigid-body mode, exactly 0.0, then the pinned-free
    beam, cos b sinh b - sin b cosh b = 0 (Blevins, Table 8-1)."""
    case = load_case(CASES / "cantilever_slender.toml").with_joint_stiffness(1, 0.0)
    result = analytic.solve(case, theory=theory, modes=10, method=method)
    assert result.frequencies_hz[0] == 0.0
    assert np.all(result.frequencies_hz[1:] > 0)
    w = 2 * math.pi * result.frequencies_hz[1:]
    bending = w[~(result.axial_energy_fraction[1:] > AXIAL_SHARE)]
    link = case.links[0]
    expected = _beta_to_omega(link, _pinned_free_beta(bending.size))
    np.testing.assert_allclose(bending, expected, rtol=CLOSED_FORM_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
def test_inextensible_equals_euler_bernoulli_bending_of_straight_arm(method: str) -> None:
    """In a straight arm axial and bending motion decouple, so dropping the axial dynamics
    removes the axial modes and leaves the bending ones (paper two-link arm at theta_2 = 0)."""
    case = load_case(CASES / "two_link_paper.toml").with_angles([0.0]).thickened(25.0)
    eb = analytic.solve(case, theory="euler-bernoulli", modes=14, method=method)
    bending, axial = _split(eb)
    assert axial.size >= 1
    inext = analytic.natural_modes(case, theory="inextensible", modes=bending.size, method=method)
    np.testing.assert_allclose(inext.omega, bending, rtol=SAME_STRUCTURE_RTOL)


@pytest.mark.parametrize("method", METHODS_UNDER_TEST)
@pytest.mark.parametrize("case_name", ["two_link_paper", "three_link_industrial"])
def test_every_mode_is_a_null_vector_of_the_characteristic_matrix(
    method: str, case_name: str
) -> None:
    """Residual check, independent of the method: the public characteristic matrix (built on
    analytic.member.basis.member_states) annihilates every mode's coefficients,
    ||M(omega_j) c_j|| <= RESIDUAL_RTOL ||M(omega_j)|| ||c_j||."""
    from analytic.paper.matrix import characteristic_matrix

    residual_rtol = 1e-10  # a null vector to ~1e-15, in a basis equal to fields' to ~1e-13
    case = load_case(CASES / f"{case_name}.toml")
    for theory in ("timoshenko", "euler-bernoulli", "inextensible"):
        found = analytic.natural_modes(case, theory=theory, modes=20, method=method)
        m = characteristic_matrix(case, theory, found.omega)
        c = found.coefficients.reshape(found.omega.size, -1)
        res = np.linalg.norm(np.einsum("mij,mj->mi", m, c), axis=1)
        scale = np.linalg.norm(m, ord=2, axis=(1, 2)) * np.linalg.norm(c, axis=1)
        assert np.all(res <= residual_rtol * scale)
