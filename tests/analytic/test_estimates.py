"""The first estimates of the dynamic-stiffness solver and the search built on them.

- The member pencil (static stiffness and mass -dK/d(omega^2) at 0 on the deformation
  coordinates) against the exact member stiffness at 0 and the classical consistent mass
  (Przemieniecki, Theory of Matrix Structural Analysis, 1968, eq. 11.39; the bar's
  rho S L / 6 [[2, 1], [1, 2]]), and for the Timoshenko member against the kinetic energy of its
  exact static shapes (Richards & Leung, J. Sound Vib. 55 (1977) 363).
- The Rayleigh-Ritz frequencies of the cut chain are upper bounds on the exact ones (min-max
  principle) and converge as the pieces shrink (fitted log-log slope); the coarser model's bound
  less the finer one's covers the finer one's error.
- One batch of counts at the clusters below the bounds brackets every root of the three-link
  arm; estimates that are wrong on purpose (too low, far too high) change the work, never the
  frequencies: the count decides.
- Hard cases through the whole search (close roots, pins, soft and stiff springs, thick links
  past their cut-off, a ten-link chain): ordered, none missing (the Wittrick-Williams count at
  the midpoints between consecutive roots), and equal to the paper method's.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mpmath
import numpy as np
import pytest

import analytic
import analytic.dynamic_stiffness.roots as solve_mod
from analytic.dynamic_stiffness import natural_modes
from analytic.dynamic_stiffness.bordered import count
from analytic.dynamic_stiffness.estimates import Estimates, ritz_frequencies, ritz_model
from analytic.dynamic_stiffness.roots import find_roots, make_chain_plan, make_postures
from analytic.dynamic_stiffness.stiffness import evaluate_members
from analytic.dynamic_stiffness.structure import member_pencil
from analytic.member.basis import member_states
from analytic.member.constants import PSI, U, V, member, member_table
from analytic.member.energies import gauss_rule
from flexmodes import Custom, Joint, Link, Manipulator, Material, Rectangle, load_case

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")
STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)

#: Closed-form matrices against the kernel's or the classical ones: a few ulps of the largest
#: entry, amplified by the transformation to deformation coordinates (entries L^2 apart).
PENCIL_RTOL = 1e-12

#: Ritz bounds are bounds up to the rounding of their eigen solver (relative 1e-13 seen).
BOUND_RTOL = 1e-11

#: The slowest motion in the cut chain converges like h^2 (linear axial pieces), bending like
#: h^4: the fitted slope of the error of the top mode is at least that of the axial motion, less
#: a margin for the pre-asymptotic range.
MIN_SLOPE = 1.8

#: Roots of the two exact methods (both refine to 1e-12; test_methods_agree asks 1e-9).
AGREE_RTOL = 1e-9

#: Wrong estimates against right ones: both refine to rtol 1e-12 from different starts.
SAME_RTOL = 1e-11


def _deformation_map(length: float) -> np.ndarray:
    """Q with d = Q q: (U0, V0, Psi0, UL, VL, PsiL) from (U0, V0, Psi0, e, b, r)."""
    q = np.eye(6)
    q[3, 0] = 1.0
    q[4, 1] = 1.0
    q[4, 2] = length
    q[5, 2] = 1.0
    return q


def _pencil(link: Link, theory: str) -> tuple[np.ndarray, np.ndarray]:
    t = member_table([link], theory)
    k0, m1 = member_pencil(t.L, t.EI, t.ES, t.kGS, t.rhoS, t.rhoI, t.axially_rigid)
    return k0[0], m1[0]


LINKS = {
    "box": load_case(CASES / "three_link_industrial.toml").links[0],
    "slender": load_case(CASES / "two_link_paper.toml").links[1],
    "stubby": Link(length=0.2, material=STEEL, section=Rectangle(width=0.05, thickness=0.1)),
}


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_member_pencil_stiffness_is_the_exact_static_stiffness(name: str, theory: str) -> None:
    link = LINKS[name]
    k0, _ = _pencil(link, theory)
    exact = evaluate_members(member_table([link], theory), np.array([0.0])).local_rel[0, 0]
    assert np.abs(k0 - exact).max() <= PENCIL_RTOL * np.abs(exact).max()


@pytest.mark.parametrize("name", sorted(LINKS))
def test_member_pencil_mass_is_the_consistent_mass(name: str) -> None:
    """Euler-Bernoulli: Przemieniecki eq. 11.39 and the bar's rho S L / 6 [[2, 1], [1, 2]],
    taken to the deformation coordinates by Q^T M Q."""
    link = LINKS[name]
    L, m = link.length, link.rhoS * link.length
    nodal = np.zeros((6, 6))
    nodal[np.ix_([0, 3], [0, 3])] = m / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    nodal[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = (
        m
        / 420.0
        * np.array(
            [
                [156, 22 * L, 54, -13 * L],
                [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                [54, 13 * L, 156, -22 * L],
                [-13 * L, -3 * L**2, -22 * L, 4 * L**2],
            ]
        )
    )
    q = _deformation_map(L)
    expected = q.T @ nodal @ q
    _, m1 = _pencil(link, "euler-bernoulli")
    assert np.abs(m1 - expected).max() <= PENCIL_RTOL * np.abs(expected).max()


@pytest.mark.parametrize("name", sorted(LINKS))
def test_timoshenko_member_mass_is_the_kinetic_energy_of_the_exact_static_shapes(
    name: str,
) -> None:
    """int rho S (U_i U_j + V_i V_j) + rho I Psi_i Psi_j over the exact member fields at
    omega = 0 (analytic.member.basis) of unit end displacements, on the deformation coordinates."""
    link = LINKS[name]
    mem = member(link, "timoshenko")
    x, w = gauss_rule(mem, 0.0)
    states = member_states(link, "timoshenko", np.array([0.0]), np.array([0.0, mem.L]))[0]
    d = np.concatenate([states[0, 0:3], states[1, 0:3]])  # end displacements, (6, 6)
    coef = np.linalg.inv(d) @ _deformation_map(mem.L)  # a test may invert
    fields = member_states(link, "timoshenko", np.array([0.0]), x)[0] @ coef
    u, v, psi = fields[:, U], fields[:, V], fields[:, PSI]
    expected = (
        mem.rhoS * np.einsum("p,pi,pj->ij", w, u, u)
        + mem.rhoS * np.einsum("p,pi,pj->ij", w, v, v)
        + mem.rhoI * np.einsum("p,pi,pj->ij", w, psi, psi)
    )
    _, m1 = _pencil(link, "timoshenko")
    # the exact fields carry cond(D) ~ 1e3 of rounding into the reference
    assert np.abs(m1 - expected).max() <= 1e3 * PENCIL_RTOL * np.abs(expected).max()


def _arms() -> dict[str, Manipulator]:
    base = load_case(CASES / "three_link_industrial.toml")
    elastic = base
    for i in (1, 2, 3):
        elastic = elastic.with_joint_stiffness(i, 3e4)
    return {
        "three-link": base.with_angles([45.0, 90.0]),
        "elastic": elastic,
        "pinned": base.with_joint_stiffness(1, 0.0).with_joint_stiffness(3, 0.0),
        "paper": load_case(CASES / "two_link_paper.toml"),
        "thick": load_case(CASES / "cantilever_thick.toml"),
    }


def _angles(arm: Manipulator) -> np.ndarray:
    return np.array([[j.angle_deg for j in arm.joints[1:]]])


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(_arms()))
def test_ritz_frequencies_are_upper_bounds_that_converge(name: str, theory: str) -> None:
    arm = _arms()[name]
    modes = 8
    exact = analytic.natural_modes(arm, theory=theory, modes=modes, method="paper").omega
    plan = make_chain_plan(arm, theory)
    shift = (plan.w_ref / 8.0) ** 2
    errors = []
    # from eight DOFs per mode (the thick cantilever's shear modes are pre-asymptotic below)
    first = math.ceil(8 * modes / (arm.n_links * plan.spec.dofs_per_piece))
    pieces = (first, 2 * first, 4 * first)
    bounds = []
    for s in pieces:
        model = ritz_model(plan.spec, np.full(arm.n_links, s))
        omega, _ = ritz_frequencies(model, _angles(arm), shift)
        bound = omega[0, :modes]
        bounds.append(bound)
        flexible = exact > 0
        assert np.all(bound[flexible] >= exact[flexible] * (1.0 - BOUND_RTOL)), s
        assert np.all(np.abs(bound[~flexible]) <= 1e-6 * exact[flexible][0])
        errors.append(bound[-1] / exact[-1] - 1.0)
    slope = -np.polyfit(np.log(pieces), np.log(errors), 1)[0]
    assert slope >= MIN_SLOPE, (errors, slope)
    # the coarser bound less the finer one covers the finer one's error
    flexible = exact > 0
    spread = (bounds[1] - bounds[2])[flexible]
    assert np.all((bounds[2] - exact)[flexible] <= spread + BOUND_RTOL * exact[flexible])


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("angles", [(45.0, 90.0), (0.0, 0.0), (90.0, -90.0), (-120.0, 30.0)])
def test_one_batch_of_counts_brackets_every_root_of_the_three_link_arm(
    angles: tuple[float, float], theory: str
) -> None:
    arm = load_case(CASES / "three_link_industrial.toml").with_angles(list(angles))
    plan = make_chain_plan(arm, theory)
    ps = make_postures(plan, _angles(arm))
    counter = solve_mod.Counter(plan, ps, dense=True)
    om, post = solve_mod._clusters(plan, ps, 10)
    points = solve_mod._merge(solve_mod._origin(1, 3, 0), om, post, counter(om, post))
    j, mm = points.j, points.members
    cells = np.flatnonzero((j[1:] > j[:-1]) & (j[:-1] < 10))
    assert cells.size == 10
    assert np.all(j[cells + 1] - j[cells] == 1)
    assert np.all(mm[cells] == mm[cells + 1])
    # and the bisection that would follow has nothing to split
    assert solve_mod._bracket(counter, points, 10) is not None and counter.batches == 1


def _wrong(factor: float, spread: float):
    def estimates(spec, angles, count, shift, **kwargs):
        good = solve_mod_estimates(spec, angles, count, shift, **kwargs)
        up = good.upper * factor
        return Estimates(
            upper=up,
            spread=np.full_like(up, spread) * up,
            rounding=np.zeros_like(up),
            dofs=good.dofs,
        )

    return estimates


solve_mod_estimates = solve_mod.estimates


def test_estimates_too_large_to_be_worth_building_are_not_built(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A thick link and 200 modes want a finer Ritz model of thousands of DOFs (dense
    O(N^3) eigenproblems, minutes): above max_dofs no estimate is made, and the search goes
    on without (the ladder and bisection), with every root found."""
    import analytic.dynamic_stiffness.estimates as ritz_mod

    arm = load_case(CASES / "cantilever_thick.toml")
    plan = make_chain_plan(arm, "euler-bernoulli")
    ps = make_postures(plan, _angles(arm))
    sizes: list[int] = []
    real = ritz_mod.ritz_frequencies

    def spy(model, angles, shift):
        sizes.append(model.n_dofs)
        return real(model, angles, shift)

    monkeypatch.setattr(ritz_mod, "ritz_frequencies", spy)
    cap = solve_mod.RITZ_MAX_DOFS
    assert ritz_mod.estimates(plan.spec, ps.angles, 200, 1.0, max_dofs=cap) is None
    assert sizes and max(sizes) <= cap
    sizes.clear()
    assert solve_mod._clusters(plan, ps, 200) is None
    assert max(sizes, default=0) <= cap
    # below the cap they are made as before
    assert ritz_mod.estimates(plan.spec, ps.angles, 10, 1.0, max_dofs=cap) is not None
    found = natural_modes(arm, theory="euler-bernoulli", modes=200)
    assert found.details["estimated"] is False
    mids = 0.5 * (found.omega[1:] + found.omega[:-1])
    np.testing.assert_array_equal(count(arm, "euler-bernoulli", mids), np.arange(1, 200))


@pytest.mark.parametrize("factor, spread", [(0.7, 0.01), (1.6, 0.0), (1.0, 0.0), (0.999, 1e-6)])
def test_wrong_estimates_change_the_work_not_the_frequencies(
    factor: float, spread: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Bounds below the roots, far above them, with no spread, or just off: the count still
    brackets every root (the ladder and the bisection take over)."""
    arm = _arms()["elastic"]
    right = natural_modes(arm, theory="timoshenko", modes=12)
    monkeypatch.setattr(solve_mod, "estimates", _wrong(factor, spread))
    wrong = natural_modes(arm, theory="timoshenko", modes=12)
    np.testing.assert_allclose(wrong.omega, right.omega, rtol=SAME_RTOL)
    assert wrong.details["count_batches"] >= right.details["count_batches"]


def _close_roots() -> Manipulator:
    """The cantilever of test_dynamic_stiffness's repeated root (second axial frequency equal
    to the fourth bending one, h = 3 pi sqrt(12) L / (2 b_4^2)), detuned by 1e-6 in depth: the
    two roots are then about 1e-6 apart."""
    mpmath.mp.dps = 40
    b4 = mpmath.findroot(lambda b: 1 / mpmath.cosh(b) + mpmath.cos(b), 7 * mpmath.pi / 2)
    h = float(3 * mpmath.pi * mpmath.sqrt(12) / (2 * b4**2)) * (1.0 + 1e-6)
    link = Link(
        length=1.0, material=STEEL, section=Custom(area=0.02 * h, second_moment=0.02 * h**3 / 12)
    )
    return Manipulator(name="close", links=(link,), joints=(Joint(),))


def _ten_links() -> Manipulator:
    rng = np.random.default_rng(11)
    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
    links, joints = [], [Joint()]
    for i, s in enumerate(rng.permutation(np.geomspace(4.0, 400.0, 10))):
        length = float(rng.uniform(0.4, 1.0))
        links.append(
            Link(
                length=length,
                material=alu,
                section=Rectangle(width=0.04, thickness=length / float(s)),
                tip_mass=float(rng.uniform(0.05, 1.0)),
                tip_inertia=float(rng.uniform(1e-5, 1e-3)),
            )
        )
        if i:
            joints.append(Joint(angle_deg=float(rng.uniform(-150, 150))))
    return Manipulator(name="ten links", links=tuple(links), joints=tuple(joints))


def _hard() -> dict[str, tuple[Manipulator, int, str]]:
    base = load_case(CASES / "three_link_industrial.toml")
    soft, stiff = base, base
    for i in (1, 2, 3):
        soft = soft.with_joint_stiffness(i, 1.0)
        stiff = stiff.with_joint_stiffness(i, 1e12)
    pins = base.with_joint_stiffness(1, 0.0).with_joint_stiffness(2, 0.0)
    thick = replace(base, links=tuple(link.thickened(6.0) for link in base.links))
    return {
        "close roots": (_close_roots(), 6, "euler-bernoulli"),
        "two pins": (pins, 10, "timoshenko"),
        "soft springs": (soft, 10, "timoshenko"),
        "stiff springs": (stiff, 10, "inextensible"),
        "thick, past cut-off": (thick, 16, "timoshenko"),
        "ten links": (_ten_links(), 30, "timoshenko"),
    }


@pytest.mark.parametrize("name", sorted(_hard()))
def test_hard_cases_are_complete_ordered_and_agree_with_the_paper_method(name: str) -> None:
    arm, modes, theory = _hard()[name]
    found = natural_modes(arm, theory=theory, modes=modes)
    omega = found.omega
    assert np.all(np.diff(omega) >= 0.0)
    distinct = np.flatnonzero(np.diff(omega) > 0.0)
    mids = 0.5 * (omega[distinct] + omega[distinct + 1])
    np.testing.assert_array_equal(count(arm, theory, mids), distinct + 1)
    assert count(arm, theory, np.array([omega[-1] * (1.0 + 1e-9)]))[0] >= modes
    paper = analytic.natural_modes(arm, theory=theory, modes=modes, method="paper").omega
    zero = (omega == 0.0) | (paper == 0.0)
    np.testing.assert_array_equal(omega[zero], paper[zero])
    np.testing.assert_allclose(omega[~zero], paper[~zero], rtol=AGREE_RTOL)
    if name == "thick, past cut-off":
        assert min(link.cutoff_omega for link in arm.links) < omega[-1]
    if name == "close roots":
        gap = np.min(np.diff(omega) / omega[1:])
        assert 1e-8 < gap < 1e-5


def test_postures_batched_equal_one_by_one() -> None:
    """find_roots on several postures at once gives each posture's roots alone."""
    arm = load_case(CASES / "three_link_industrial.toml")
    angles = np.array([[45.0, 90.0], [0.0, 0.0], [-120.0, 30.0], [170.0, -170.0]])
    plan = make_chain_plan(arm, "timoshenko")
    together = find_roots(plan, make_postures(plan, angles), 8, 1e-12, dense=True)
    for p, row in enumerate(angles):
        alone = find_roots(plan, make_postures(plan, row[None]), 8, 1e-12, dense=True)
        got = together.omega[together.post == p]
        np.testing.assert_allclose(got, alone.omega, rtol=1e-12)
