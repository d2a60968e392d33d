"""The dynamic-stiffness solver: members, assembly, roots and mode shapes.

References: the classical static stiffness matrices (Przemieniecki, Theory of Matrix
Structural Analysis, 1968, eqs. 5.116 and 11.39 for the consistent mass), the closed form of
the axial dynamic stiffness, the energy identity -dK/d(omega^2) = int rho (U_i U_j + V_i V_j)
+ rho I Psi_i Psi_j of exact member shape functions (Richards & Leung, J. Sound Vib. 55 (1977)
363), member subdivision, the conditions of docs/FORMULATION.md written out here
independently of the assembly, and closed-form frequency equations (FORMULATION.md: the
Euler-Bernoulli cantilever; Blevins, Formulas for Natural Frequency and Mode Shape, Table 8-1
case 4, for the tip body) solved with mpmath at 40 digits.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mpmath
import numpy as np
import pytest

from analytic.dynamic_stiffness import (
    assemble,
    dofs,
    member_stiffness,
    natural_modes,
)
from analytic.dynamic_stiffness.stiffness import AXIAL, BENDING, end_matrices, evaluate_members
from analytic.member.basis import end_states, member_states
from analytic.member.constants import PSI, M, N, T, U, V, member, member_table
from analytic.member.energies import gauss_rule
from analytic.member.wavenumbers import regime_breakpoints
from analytic.request import check_omega
from analytic.shapes import sample_modes
from flexmodes import Box, Custom, Joint, Link, Manipulator, Material, Rectangle, load_case
from flexmodes.model import stations

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
ALU = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
LINKS = {
    "slender": load_case(CASES / "two_link_paper.toml").links[1],  # L/h = 900
    "stubby": Link(length=0.2, material=STEEL, section=Rectangle(width=0.05, thickness=0.1)),
    "box": Link(length=1.2, material=ALU, section=Box(width=0.08, thickness=0.12, wall=0.005)),
}

#: Lean end states against member_states: the same closed forms, and a low-regime transfer
#: matrix from another Pade implementation; both a few ulps of each column's size (6e-14 seen).
END_STATE_RTOL = 2e-13

#: Dynamic stiffness from the lean states against the one from member_states, relative to the
#: matrix norm, where no block is near its pole (there both are dominated by the same
#: rank-one term): the states' few ulps times cond(D), 3e-15 seen.
STIFFNESS_RTOL = 1e-13

#: Closed-form matrices (static stiffness, axial dynamic stiffness): a few ulps.
CLOSED_RTOL = 1e-12

#: -dK/d(omega^2) by a three-level Richardson extrapolation of difference quotients in omega^2
#: with steps h^2 M = 1e-3 ||K|| at 0 (1e-4 omega^2 elsewhere): truncation about (1e-3)^3,
#: rounding about 1e-15 / 1e-4 amplified tenfold by the extrapolation.
DERIVATIVE_RTOL = 2e-7

#: Condensing the middle node of two half members: K_half is up to 1e3 larger than K near the
#: halves' first clamped-clamped frequencies, so the 1e-15 of each half grows to about 1e-12.
CONDENSE_RTOL = 1e-10

#: Roots of closed-form frequency equations: relative 1e-12, the accuracy asked of the solver.
ROOT_RTOL = 1e-12

#: FORMULATION.md conditions evaluated on the modes: displacement (force) residuals relative to
#: the largest end displacement (force) of the mode; K q = 0 holds to 1e-15 and the member
#: coefficients c = D^{-1} d keep it to cond(D) * 1e-15.
CONDITION_RTOL = 1e-9

#: Rigid-body mode shapes: a rotation about a joint to rounding.
RIGID_RTOL = 1e-10


def member_stiffness_from_basis(link: Link, theory: str, omega) -> np.ndarray:
    """The test reference for :func:`analytic.dynamic_stiffness.member_stiffness`, from
    :func:`analytic.member.basis.member_states` itself.

    The reference for the lean evaluation: K = F D^{-1} with the basis states at x = 0 and L
    (axial and bending blocks solved separately; the inextensible axial block as in
    :func:`member_stiffness`). Shape (m, 6, 6).
    """
    omega = check_omega(omega)
    table = member_table([link], theory)
    states = member_states(link, theory, omega, np.array([0.0, link.length]))
    d, f = end_matrices(states)
    out = np.zeros((omega.size, 6, 6))
    if theory == "inextensible":
        out[:, AXIAL[:, None], AXIAL[None, :]] = (
            -0.5 * omega[:, None, None] ** 2 * (link.rhoS * link.length) * np.eye(2)
        )
    else:
        da, fa = d[:, AXIAL][:, :, 0:2], f[:, AXIAL][:, :, 0:2]
        out[:, AXIAL[:, None], AXIAL[None, :]] = _solve_right(fa, da)
    db, fb = d[:, BENDING][:, :, 2:6], f[:, BENDING][:, :, 2:6]
    force = float(table.force_scale[0])
    sd = np.array([link.length, 1.0, link.length, 1.0])
    sf = force * np.array([1.0, link.length, 1.0, link.length])
    k_hat = _solve_right(fb / sf[:, None], db / sd[:, None])
    out[:, BENDING[:, None], BENDING[None, :]] = k_hat * sf[:, None] / sd[None, :]
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def _solve_right(f: np.ndarray, d: np.ndarray) -> np.ndarray:
    """F D^{-1} by a solve: D^T X^T = F^T."""
    return np.swapaxes(np.linalg.solve(np.swapaxes(d, -1, -2), np.swapaxes(f, -1, -2)), -1, -2)


def _frequencies(mem) -> np.ndarray:
    """Trial frequencies around every regime breakpoint and the cut-off, and a wide sweep."""
    bp = regime_breakpoints(mem)
    ws = [0.0, 1.0, *(bp * (1 - 1e-9)), *(bp * (1 + 1e-9)), *(bp * 3.0)]
    if mem.timoshenko:
        wc = mem.cutoff_omega
        ws += [wc, wc * (1 + 1e-9), wc * (1 - 1e-9), 0.5 * wc, 1.5 * wc, 4.0 * wc]
    ws += list(np.geomspace(1.0, 1e3, 25) * bp[0])
    return np.array(ws)


# --------------------------------------------------------------------------------------------
# Members
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_lean_end_states_equal_member_states(name: str, theory: str) -> None:
    link = LINKS[name]
    mem = member(link, theory)
    omega = _frequencies(mem)
    lean = end_states(member_table([link], theory), omega)[:, 0]
    ref = member_states(link, theory, omega, np.array([0.0, link.length]))
    scales = mem.state_scales[None, None, :, None]
    size = np.abs(ref / scales).max(axis=(1, 2))  # (m, 6) per column
    err = np.abs((lean - ref) / scales).max(axis=(1, 2))
    live = size > 1e-250
    assert (err[live] / size[live]).max() < END_STATE_RTOL


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_member_stiffness_equals_the_basis_reference(name: str, theory: str) -> None:
    link = LINKS[name]
    omega = _frequencies(member(link, theory))
    lean = member_stiffness(link, theory, omega)
    ref = member_stiffness_from_basis(link, theory, omega)
    # compare where no block of the member is near a pole (there both are dominated by the
    # same rank-one term, known to the conditioning of D only)
    ok = ~evaluate_members(member_table([link], theory), omega).near.any(axis=(1, 2))
    scale = np.abs(ref).max(axis=(1, 2), keepdims=True)
    err = (np.abs(lean - ref) / scale).max(axis=(1, 2))
    assert ok.sum() > 20
    assert err[ok].max() < STIFFNESS_RTOL


@pytest.mark.parametrize("theory", ("timoshenko", "euler-bernoulli"))
@pytest.mark.parametrize("name", sorted(LINKS))
def test_f_d_inverse_is_symmetric(name: str, theory: str) -> None:
    """K = F D^{-1} before any symmetrisation: reciprocity of the exact member."""
    link = LINKS[name]
    omega = _frequencies(member(link, theory))[2:]
    d, f = end_matrices(member_states(link, theory, omega, np.array([0.0, link.length])))
    k = np.linalg.solve(np.swapaxes(d, -1, -2), np.swapaxes(f, -1, -2))
    k = np.swapaxes(k, -1, -2)
    s = np.array([1 / link.length, 1 / link.length, 1.0] * 2)  # displacements to O(1)
    k = k / s[None, None, :] / s[None, :, None]
    asym = np.abs(k - np.swapaxes(k, -1, -2)).max(axis=(1, 2))
    assert (asym / np.abs(k).max(axis=(1, 2))).max() < 1e-11


def _static_bending(link: Link, phi: float) -> np.ndarray:
    """Przemieniecki eq. 5.116 on (V0, Psi0, VL, PsiL) with phi = 12 E I / (k G S L^2)."""
    L = link.length
    c = link.EI / ((1.0 + phi) * L**3)
    return c * np.array(
        [
            [12, 6 * L, -12, 6 * L],
            [6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2],
            [-12, -6 * L, 12, -6 * L],
            [6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2],
        ]
    )


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_static_stiffness_is_the_classical_one(name: str, theory: str) -> None:
    link = LINKS[name]
    k0 = member_stiffness(link, theory, 0.0)[0]
    phi = 12.0 * link.EI / (link.kGS * link.length**2) if theory == "timoshenko" else 0.0
    bend = k0[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])]
    expected = _static_bending(link, phi)
    assert np.abs(bend - expected).max() < CLOSED_RTOL * np.abs(expected).max()
    axial = k0[np.ix_([0, 3], [0, 3])]
    if theory == "inextensible":
        np.testing.assert_array_equal(axial, 0.0)  # rigid: no stiffness, no penalty
    else:
        ea = link.ES / link.length * np.array([[1.0, -1.0], [-1.0, 1.0]])
        assert np.abs(axial - ea).max() < CLOSED_RTOL * link.ES / link.length
    # axial and bending decouple in the link frame
    assert np.all(k0[np.ix_([0, 3], [1, 2, 4, 5])] == 0.0)


@pytest.mark.parametrize("name", sorted(LINKS))
def test_axial_block_from_the_basis_is_the_closed_form(name: str) -> None:
    """E S kappa / L [[cot kappa, -csc kappa], [-csc kappa, cot kappa]], kappa = omega L / c."""
    link = LINKS[name]
    c = link.material.wave_speed
    kappa = np.array([1e-3, 0.5, 1.0, 2.0, 3.0, 4.0, 7.5, 20.3, 101.7])
    k = member_stiffness_from_basis(link, "euler-bernoulli", kappa * c / link.length)
    got = k[:, [0, 3]][:, :, [0, 3]]
    ref = np.empty_like(got)
    ref[:, 0, 0] = ref[:, 1, 1] = kappa / np.tan(kappa)
    ref[:, 0, 1] = ref[:, 1, 0] = -kappa / np.sin(kappa)
    ref *= link.ES / link.length
    assert np.abs(got - ref).max() < CLOSED_RTOL * np.abs(ref).max()


def test_inextensible_axial_block_is_the_rigid_translation_inertia() -> None:
    link = LINKS["box"]
    omega = np.array([0.0, 10.0, 1e3, 1e5])
    k = member_stiffness(link, "inextensible", omega)[:, [0, 3]][:, :, [0, 3]]
    expected = -0.5 * omega[:, None, None] ** 2 * link.rhoS * link.length * np.eye(2)
    np.testing.assert_allclose(k, expected, rtol=1e-15, atol=0.0)


def _richardson_derivative(link: Link, theory: str, omega: float, h2: float) -> np.ndarray:
    """-dK/d(omega^2) at omega by central differences in omega^2 (one-sided at 0), three
    levels of Richardson extrapolation."""

    def quotient(step: float) -> np.ndarray:
        if omega == 0.0:
            ks = member_stiffness(link, theory, np.sqrt(np.array([0.0, step])))
            return -(ks[1] - ks[0]) / step
        w2 = omega**2
        ks = member_stiffness(link, theory, np.sqrt(np.array([w2 - step, w2 + step])))
        return -(ks[1] - ks[0]) / (2.0 * step)

    order = 1 if omega == 0.0 else 2
    d = [quotient(h2 / 2**k) for k in range(3)]
    r1 = [(2**order * d[k + 1] - d[k]) / (2**order - 1) for k in range(2)]
    return (2 ** (2 * order) * r1[1] - r1[0]) / (2 ** (2 * order) - 1)


def test_mass_matrix_at_zero_frequency_is_the_consistent_one() -> None:
    """-dK/d(omega^2) at 0: Przemieniecki eq. 11.39 (Euler-Bernoulli) and rho S L / 6
    [[2, 1], [1, 2]] (bar)."""
    link = LINKS["box"]
    L, m = link.length, link.rhoS * link.length
    k0 = np.abs(member_stiffness(link, "euler-bernoulli", 0.0)[0]).max()
    mass = _richardson_derivative(link, "euler-bernoulli", 0.0, 1e-3 * k0 / m)
    bend = (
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
    axial = m / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    got_b = mass[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])]
    got_a = mass[np.ix_([0, 3], [0, 3])]
    assert np.abs(got_b - bend).max() < DERIVATIVE_RTOL * np.abs(bend).max()
    assert np.abs(got_a - axial).max() < DERIVATIVE_RTOL * np.abs(axial).max()


def _kinetic_matrix(link: Link, theory: str, omega: float) -> np.ndarray:
    """int rho S (U_i U_j + V_i V_j) + rho I Psi_i Psi_j dx over the exact member fields of
    unit end displacements at omega (coefficients D^{-1})."""
    mem = member(link, theory)
    x, w = gauss_rule(mem, omega)
    d, _ = end_matrices(member_states(link, theory, np.array([omega]), np.array([0, mem.L])))
    coef = np.linalg.inv(d[0])  # columns: unit end displacements (a test may invert)
    fields = member_states(link, theory, np.array([omega]), x)[0] @ coef  # (p, 6, 6)
    u, v, psi = fields[:, U], fields[:, V], fields[:, PSI]
    return (
        mem.rhoS * np.einsum("p,pi,pj->ij", w, u, u)
        + mem.rhoS * np.einsum("p,pi,pj->ij", w, v, v)
        + mem.rhoI * np.einsum("p,pi,pj->ij", w, psi, psi)
    )


@pytest.mark.parametrize("theory", ("timoshenko", "euler-bernoulli"))
@pytest.mark.parametrize("name", ("stubby", "box"))
def test_stiffness_derivative_is_the_kinetic_energy_of_the_exact_shapes(
    name: str, theory: str
) -> None:
    """-dK/d(omega^2) = int rho S (U_i U_j + V_i V_j) + rho I Psi_i Psi_j at any omega (also
    above the Timoshenko cut-off): it holds at 0 (the consistent mass) and everywhere."""
    link = LINKS[name]
    mem = member(link, theory)
    first_cc = (4.730 / link.length) ** 2 * math.sqrt(link.EI / link.rhoS)
    omegas = [0.0, 0.3 * first_cc, 1.7 * first_cc, 5.3 * first_cc]
    if mem.timoshenko:
        omegas += [0.97 * mem.cutoff_omega, 1.31 * mem.cutoff_omega]
    for omega in omegas:
        k = member_stiffness(link, theory, np.array([omega]))[0]
        h2 = 1e-3 * np.abs(k).max() / (link.rhoS * link.length) if omega == 0 else 1e-4 * omega**2
        got = _richardson_derivative(link, theory, omega, h2)
        ref = _kinetic_matrix(link, theory, omega)
        assert np.abs(got - ref).max() < DERIVATIVE_RTOL * np.abs(ref).max(), omega


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_two_half_members_condense_to_the_whole(name: str, theory: str) -> None:
    """Two collinear halves with the middle node condensed out give the member's K."""
    link = LINKS[name]
    half = replace(link, length=0.5 * link.length)
    mem = member(link, theory)
    omega = _frequencies(mem)[2:]
    k = member_stiffness(link, theory, omega)
    kh = member_stiffness(half, theory, omega)
    dofs_ = [1, 2, 4, 5] if theory == "inextensible" else list(range(6))
    n = len(dofs_) // 2
    big = np.zeros((omega.size, 3 * n, 3 * n))
    sel = np.ix_(dofs_, dofs_)
    khs = kh[:, sel[0], sel[1]]
    big[:, : 2 * n, : 2 * n] += khs
    big[:, n:, n:] += khs
    outer = np.r_[0:n, 2 * n : 3 * n]
    mid = np.r_[n : 2 * n]
    kaa = big[:, outer][:, :, outer]
    kab = big[:, outer][:, :, mid]
    kbb = big[:, mid][:, :, mid]
    cond = kaa - kab @ np.linalg.solve(kbb, np.swapaxes(kab, -1, -2))
    ref = k[:, sel[0], sel[1]]
    # away from the poles of the halves and of the whole (where either is infinite)
    size = np.maximum(np.abs(ref).max(axis=(1, 2)), np.abs(khs).max(axis=(1, 2)))
    finite = size < 1e3 * np.abs(ref).max(axis=(1, 2))
    err = np.abs(cond - ref).max(axis=(1, 2)) / size
    assert finite.sum() > 20
    assert err[finite].max() < CONDENSE_RTOL


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


def test_single_link_assembly_is_the_tip_block_whatever_the_shoulder_angle() -> None:
    """Clamped at O1, one link: the DOFs are its extension e1 = U(L), deflection b1 = V(L)
    and bending rotation r1 = Psi(L), so K is the member's tip block; theta_1 does not
    enter."""
    link = LINKS["box"]
    omega = np.array([0.0, 50.0, 700.0])
    tip = member_stiffness(link, "euler-bernoulli", omega)[:, 3:, 3:]
    for angle in (0.0, 30.0):
        arm = Manipulator(name="one", links=(link,), joints=(Joint(angle_deg=angle),))
        k = assemble(arm, "euler-bernoulli", omega)
        assert dofs(arm, "euler-bernoulli").labels == ("e1", "b1", "r1")
        assert np.abs(k - tip).max() < 1e-12 * np.abs(tip).max()


def test_assembly_is_symmetric_and_its_static_null_space_counts_the_pins() -> None:
    arm = load_case(CASES / "three_link_industrial.toml")
    for pins, manip in [
        (0, arm),
        (1, arm.with_joint_stiffness(1, 0.0)),
        (2, arm.with_joint_stiffness(1, 0.0).with_joint_stiffness(3, 0.0)),
        (
            3,
            arm.with_joint_stiffness(1, 0.0)
            .with_joint_stiffness(2, 0.0)
            .with_joint_stiffness(3, 0.0),
        ),
    ]:
        for theory in THEORIES:
            k = assemble(manip, theory, np.array([0.0, 321.0]))
            assert np.abs(k - np.swapaxes(k, 1, 2)).max() <= 1e-15 * np.abs(k).max()
            s = dofs(manip, theory).scale
            sv = np.linalg.svd(k[0] * s[:, None] * s[None, :], compute_uv=False)
            assert np.count_nonzero(sv < 1e-12 * sv[0]) == pins == manip.n_pins


def _arms() -> dict[str, Manipulator]:
    base = load_case(CASES / "three_link_industrial.toml")
    elastic = base
    for i in (1, 2, 3):
        elastic = elastic.with_joint_stiffness(i, 2e4)
    pinned = base.with_joint_stiffness(1, 5e3).with_joint_stiffness(3, 0.0)
    return {
        "rigid": base.with_angles([30.0, -70.0]),
        "elastic": elastic,
        "pinned": pinned,
        "paper": load_case(CASES / "two_link_paper.toml").thickened(10.0),
    }


def _condition_residuals(arm: Manipulator, theory: str, omega: float, coef: np.ndarray):
    """The conditions of docs/FORMULATION.md evaluated on one mode, written out here
    independently of the assembly: (displacement residuals, force residuals), each relative
    to the largest end displacement / end force of the mode."""
    ends = [
        member_states(link, theory, np.array([omega]), np.array([0.0, link.length]))[0] @ c
        for link, c in zip(arm.links, coef, strict=True)
    ]  # (2, 6) each: x = 0, x = L
    w2 = omega**2
    disp, force = [], []
    j1 = arm.joints[0]
    y0 = ends[0][0]
    disp += [y0[U], y0[V]]
    if j1.is_rigid:
        disp.append(y0[PSI])
    else:
        force.append(y0[M] - j1.stiffness * y0[PSI])
    for i in range(1, arm.n_links):
        before, after = ends[i - 1][1], ends[i][0]
        body = arm.links[i - 1]
        th = arm.joints[i].angle
        c, s = math.cos(th), math.sin(th)
        disp.append(after[U] - (before[U] * c + before[V] * s))
        disp.append(after[V] - (-before[U] * s + before[V] * c))
        force.append(before[N] - w2 * body.tip_mass * before[U] - (after[N] * c - after[T] * s))
        force.append(before[T] - w2 * body.tip_mass * before[V] - (after[N] * s + after[T] * c))
        ang = w2 * body.tip_inertia * before[PSI]
        if arm.joints[i].is_rigid:
            disp.append(after[PSI] - before[PSI])
            force.append(before[M] - ang - after[M])
        else:
            k = arm.joints[i].stiffness
            force.append(after[M] - k * (after[PSI] - before[PSI]))
            force.append(before[M] - ang - k * (after[PSI] - before[PSI]))
    tip, last = ends[-1][1], arm.links[-1]
    force.append(tip[N] - w2 * last.tip_mass * tip[U])
    force.append(tip[T] - w2 * last.tip_mass * tip[V])
    force.append(tip[M] - w2 * last.tip_inertia * tip[PSI])
    dsize = max(np.abs(e[:, [U, V]]).max() for e in ends)
    lengths = [link.length for link in arm.links]
    dsize = max(dsize, max(np.abs(e[:, PSI]).max() * L for e, L in zip(ends, lengths, strict=True)))
    fsize = max(np.abs(e[:, [N, T]]).max() for e in ends)
    fsize = max(fsize, max(np.abs(e[:, M]).max() / L for e, L in zip(ends, lengths, strict=True)))
    # a rigid-body mode carries no forces at all: measure them against E I / L^3 times its
    # displacements
    fsize = max(fsize, max(link.EI / link.length**3 for link in arm.links) * dsize)
    # moments enter the force list as N m: compare them per length of their link
    return np.abs(disp).max() / dsize, np.abs(force).max() / (fsize * max(lengths))


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("arm", ["rigid", "elastic", "pinned", "paper"])
def test_modes_satisfy_the_formulation_conditions(arm: str, theory: str) -> None:
    manip = _arms()[arm]
    found = natural_modes(manip, theory=theory, modes=14)
    assert found.omega.shape == (14,) and found.coefficients.shape == (14, manip.n_links, 6)
    for omega, coef in zip(found.omega, found.coefficients, strict=True):
        d_res, f_res = _condition_residuals(manip, theory, float(omega), coef)
        assert d_res < CONDITION_RTOL and f_res < CONDITION_RTOL, (omega, d_res, f_res)
    assert max(found.details["residual"]) < 1e-13


# --------------------------------------------------------------------------------------------
# Roots against closed forms
# --------------------------------------------------------------------------------------------


def _cantilever_reference(link: Link, count: int) -> np.ndarray:
    """Clamped-free Euler-Bernoulli bending roots of 1 + cos b cosh b = 0 (written
    1 / cosh b + cos b = 0) and bar frequencies (2 m - 1) pi c / (2 L), rad/s."""
    mpmath.mp.dps = 40
    L = mpmath.mpf(link.length)
    scale = mpmath.sqrt(mpmath.mpf(link.EI) / mpmath.mpf(link.rhoS)) / L**2
    bend = [
        mpmath.findroot(lambda b: 1 / mpmath.cosh(b) + mpmath.cos(b), (2 * k - 1) * mpmath.pi / 2)
        for k in range(1, count + 1)
    ]
    c = mpmath.sqrt(mpmath.mpf(link.E) / mpmath.mpf(link.rho))
    axial = [(2 * k - 1) * mpmath.pi * c / (2 * L) for k in range(1, count + 1)]
    values = sorted([float(b**2 * scale) for b in bend] + [float(a) for a in axial])
    return np.array(values[:count])


def test_euler_bernoulli_cantilever_to_twelve_digits() -> None:
    """30 modes of the slender cantilever, through the range where the clamped-free roots
    approach the clamped-clamped poles of the member (within e^-b: modes 6 to 20 sit within
    1e-8 to 1e-16 of a pole, where a plain K loses its precision)."""
    arm = load_case(CASES / "cantilever_slender.toml")
    found = natural_modes(arm, theory="euler-bernoulli", modes=30)
    ref = _cantilever_reference(arm.links[0], 30)
    assert np.abs(found.omega / ref - 1.0).max() < ROOT_RTOL
    assert max(found.details["residual"]) < 1e-13


def test_tip_body_cantilever_to_twelve_digits() -> None:
    """Blevins (Table 8-1, case 4), with m = rho S L, mu = M / m, j = J / (m L^2):
    1 + cos b cosh b + b mu (cos b sinh b - sin b cosh b) - b^3 j (cosh b sin b + sinh b cos b)
    + b^4 mu j (1 - cos b cosh b) = 0, divided through by cosh b."""
    arm = load_case(CASES / "cantilever_tip_mass.toml")
    link = arm.links[0]
    found = natural_modes(arm, theory="inextensible", modes=8)
    mpmath.mp.dps = 40
    m = mpmath.mpf(link.rhoS) * link.length
    mu = mpmath.mpf(link.tip_mass) / m
    j = mpmath.mpf(link.tip_inertia) / (m * mpmath.mpf(link.length) ** 2)

    def eq(b):
        sech, t = 1 / mpmath.cosh(b), mpmath.tanh(b)
        c, s = mpmath.cos(b), mpmath.sin(b)
        return sech + c + b * mu * (c * t - s) - b**3 * j * (s + t * c) + b**4 * mu * j * (sech - c)

    scale = mpmath.sqrt(mpmath.mpf(link.EI) / link.rhoS) / mpmath.mpf(link.length) ** 2
    for omega in found.omega:
        b0 = mpmath.sqrt(mpmath.mpf(float(omega)) / scale)
        root = mpmath.findroot(eq, b0)
        assert abs(float(root**2 * scale) / float(omega) - 1.0) < ROOT_RTOL


def test_coincident_member_frequency() -> None:
    """A straight chain of a 1 m and a 0.5 m bar: its second axial mode sin(pi x / L1) has a
    node at the joint, so at omega = pi c / L1 the first link vibrates in its clamped-clamped
    mode with both ends still. The root sits on a pole of that member's K; D is singular and
    the member's internal mode comes from its null space."""
    sec = Rectangle(width=0.02, thickness=0.01)
    arm = Manipulator(
        name="bars",
        links=(
            Link(length=1.0, material=STEEL, section=sec),
            Link(length=0.5, material=STEEL, section=sec),
        ),
        joints=(Joint(), Joint()),
    )
    c = STEEL.wave_speed
    target = math.pi * c / 1.0
    found = natural_modes(arm, theory="euler-bernoulli", modes=40)
    j = int(np.argmin(np.abs(found.omega - target)))
    assert abs(found.omega[j] / target - 1.0) < ROOT_RTOL
    assert found.details["coincident"][j]
    assert found.details["residual"][j] < 1e-12
    u, v = sample_modes(arm, "euler-bernoulli", found)
    st = stations(arm)
    x = st.x + np.array([[0.0], [1.0]])  # distance from the base along the straight chain
    shape = np.sin(math.pi * x)
    got = u[j]
    mac = np.sum(got * shape) ** 2 / (np.sum(got**2) * np.sum(shape**2))
    assert mac > 1.0 - 1e-12
    # no bending: the null vector carries bending coefficients at 1e-11 of the axial ones
    # (rounding), whose displacements are 1e5 larger per unit coefficient (the axial basis is
    # normalised by its force: U ~ F L / (E S) = 1e-5 L)
    assert np.abs(v[j]).max() < 1e-8 * np.abs(got).max()


def test_repeated_root_is_reported_with_its_multiplicity() -> None:
    """A straight cantilever whose depth makes its second axial frequency equal its fourth
    bending one, h = 3 pi sqrt(12) L / (2 b_4^2): the two decoupled modes share one
    frequency (to rounding) and both shapes are returned."""
    mpmath.mp.dps = 40
    b4 = mpmath.findroot(lambda b: 1 / mpmath.cosh(b) + mpmath.cos(b), 7 * mpmath.pi / 2)
    L = 1.0
    h = float(3 * mpmath.pi * mpmath.sqrt(12) * L / (2 * b4**2))
    link = Link(
        length=L, material=STEEL, section=Custom(area=0.02 * h, second_moment=0.02 * h**3 / 12)
    )
    arm = Manipulator(name="tuned", links=(link,), joints=(Joint(),))
    found = natural_modes(arm, theory="euler-bernoulli", modes=6)
    target = 3 * math.pi * STEEL.wave_speed / (2 * L)
    close = np.flatnonzero(np.abs(found.omega / target - 1.0) < 1e-12)
    assert close.size == 2
    assert all(found.details["multiplicity"][k] == 2 for k in close)
    u, v = sample_modes(arm, "euler-bernoulli", found)
    # the pair spans one purely axial and one purely bending shape: some combination of the
    # two has no axial part, another no transverse part
    for part in (u[close, 0], v[close, 0]):
        sv = np.linalg.svd(part, compute_uv=False)
        assert sv[1] < 1e-8 * sv[0]


def test_rigid_body_modes_are_exact_zeros_and_rotations() -> None:
    base = load_case(CASES / "three_link_industrial.toml")
    one = base.with_joint_stiffness(1, 0.0)
    found = natural_modes(one, theory="timoshenko", modes=3)
    assert found.omega[0] == 0.0 and found.omega[1] > 0.0
    u, v = sample_modes(one, "timoshenko", found)
    st = stations(one)
    g = st.to_global(u[0], v[0])
    rot = np.stack([-st.points[:, 1], st.points[:, 0]], axis=1)  # rotation about O1
    coef = np.sum(g * rot) / np.sum(rot * rot)
    assert np.abs(g - coef * rot).max() < RIGID_RTOL * np.abs(g).max()
    two = one.with_joint_stiffness(3, 0.0)
    found2 = natural_modes(two, theory="euler-bernoulli", modes=4)
    np.testing.assert_array_equal(found2.omega[:2], 0.0)
    assert found2.details["multiplicity"][:2] == [2, 2]
    assert found2.omega[2] > 0.0


def test_inextensible_stiff_second_link_is_a_tip_body() -> None:
    """An L-shaped arm whose second link is (nearly) rigid in bending: with inextensible links
    it acts on the first as a tip body of mass m2 = rho S2 L2 and inertia m2 L2^2 / 3 about
    O2, the first link's tip staying still along its axis, so link 2's rigid axial translation
    (the first link's transverse motion) carries its full inertia rho S2 L2."""
    tube = load_case(CASES / "cantilever_tip_mass.toml").links[0]
    link1 = replace(tube, tip_mass=0.0, tip_inertia=0.0)
    sec = Custom(area=tube.area, second_moment=tube.second_moment * 1e6)
    link2 = Link(length=0.3, material=tube.material, section=sec)
    arm = Manipulator(name="L", links=(link1, link2), joints=(Joint(), Joint(angle_deg=90.0)))
    found = natural_modes(arm, theory="inextensible", modes=3)
    m2 = link2.rhoS * link2.length
    body = replace(tube, tip_mass=m2, tip_inertia=m2 * link2.length**2 / 3)
    ref = natural_modes(
        Manipulator(name="body", links=(body,), joints=(Joint(),)), theory="inextensible", modes=3
    )
    # link 2 (I x 1e6) adds a bending compliance of relative size about 1e-6 (the error falls
    # like 1/factor from 1e2 to 1e6, seen; beyond, the conditioning eps * factor takes over)
    np.testing.assert_allclose(found.omega, ref.omega, rtol=1e-6)


def test_shoulder_angle_changes_nothing() -> None:
    arm = load_case(CASES / "three_link_industrial.toml")
    turned = replace(arm, joints=(Joint(angle_deg=37.0), *arm.joints[1:]))
    a = natural_modes(arm, theory="timoshenko", modes=12).omega
    b = natural_modes(turned, theory="timoshenko", modes=12).omega
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_elastic_joints_tend_to_rigid_and_zero_is_a_pin() -> None:
    arm = load_case(CASES / "three_link_industrial.toml")
    rigid = natural_modes(arm, theory="euler-bernoulli", modes=10).omega
    stiff = arm
    for i in (1, 2, 3):
        stiff = stiff.with_joint_stiffness(i, 1e13)
    np.testing.assert_allclose(
        natural_modes(stiff, theory="euler-bernoulli", modes=10).omega, rigid, rtol=1e-6
    )
    pin = natural_modes(arm.with_joint_stiffness(2, 0.0), theory="euler-bernoulli", modes=4)
    assert pin.omega[0] == 0.0
    soft = natural_modes(arm.with_joint_stiffness(2, 1e-6), theory="euler-bernoulli", modes=4)
    np.testing.assert_allclose(soft.omega[1:], pin.omega[1:], rtol=1e-6)


def test_rejects_bad_requests() -> None:
    arm = load_case(CASES / "cantilever_slender.toml")
    with pytest.raises(ValueError, match="modes"):
        natural_modes(arm, theory="timoshenko", modes=0)
    with pytest.raises(ValueError, match="theory"):
        natural_modes(arm, theory="rayleigh", modes=3)
    with pytest.raises(ValueError, match="omega"):
        member_stiffness(arm.links[0], "timoshenko", -1.0)
