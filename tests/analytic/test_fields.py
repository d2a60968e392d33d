"""The bounded member basis of analytic.member.basis against the field equations themselves.

Reference: the first-order form y' = A(omega) y of the field equations of
docs/FORMULATION.md, state y = (U, V, Psi, N, T, M), integrated exactly over a short step by
mpmath's matrix exponential at 50 digits. A step at most half a wavelength long keeps the
growth over the step below e, so the comparison measures the basis and not the propagation.
"""

from __future__ import annotations

import math
from pathlib import Path

import mpmath
import numpy as np
import pytest
from scipy.linalg import subspace_angles

import analytic
from analytic.member.basis import basis_states, end_states, expm_batch, member_states
from analytic.member.constants import exact_cos_sin_deg, member, member_table
from analytic.member.energies import strain_energies
from analytic.member.wavenumbers import TAU, Z2_HYBRID, regime, regime_breakpoints, wavenumbers
from flexmodes import Box, Joint, Link, Manipulator, Material, Rectangle, load_case

CASES = Path(__file__).resolve().parents[2] / "cases"

#: Worst relative error of a basis column over one step. The closed forms are accurate to a
#: few ulps; the near-cut-off states of a very slender link (z2 = sqrt(|mu_-|) L ~ 3e3) carry
#: the conditioning eps * z2 ~ 1e-12 of the trigonometric evaluation itself.
FIELD_RTOL = 5e-12

#: Columns smaller than this (reference-scaled) are subnormal-adjacent and left out.
UNDERFLOW = 1e-250

#: Largest principal angle (rad) between the end-state spaces of two bases at one frequency;
#: both spaces are computed to about 1e-14 and the angle is insensitive to column scaling.
SUBSPACE_ATOL = 1e-10

#: The low-regime transfer matrix over the whole link (growth below e^TAU, oscillation below
#: Z2_HYBRID) against mpmath: a Pade(13) exponential of the balanced matrix, a few ulps of its
#: norm (2e-15 to 1e-14 seen).
LOW_RTOL = 1e-13

#: One call over several members and stations against one call per member: the same kernel
#: on the same numbers, only batched differently (bitwise equal in practice).
BATCH_RTOL = 1e-15

THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
LINKS = {
    # L/h = 833: the paper's slender link
    "slender": load_case(CASES / "two_link_paper.toml").links[1],
    # L/h = 2: as thick as a manipulator link gets
    "stubby": Link(length=0.2, material=STEEL, section=Rectangle(width=0.05, thickness=0.1)),
    # the industrial box link (k = 0.56)
    "box": Link(
        length=1.2,
        material=Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33),
        section=Box(width=0.08, thickness=0.12, wall=0.005),
    ),
}


def _a_matrix(mem, omega: float):
    w2 = mpmath.mpf(omega) ** 2
    a = mpmath.zeros(6, 6)
    if not mem.axially_rigid:
        a[0, 3] = mpmath.mpf(1) / mem.ES
    a[3, 0] = -w2 * mem.rhoS
    a[1, 2] = 1
    if mem.timoshenko:
        a[1, 4] = mpmath.mpf(1) / mem.kGS
    a[2, 5] = mpmath.mpf(1) / mem.EI
    a[4, 1] = -w2 * mem.rhoS
    a[5, 4] = -1
    a[5, 2] = -w2 * mem.rhoI
    return a


def _test_frequencies(mem) -> np.ndarray:
    bp = regime_breakpoints(mem)
    ws = [0.0, 1.0, *(bp * (1 - 1e-9)), *(bp * (1 + 1e-9)), *(bp * 3.0)]
    if mem.timoshenko:
        wc = mem.cutoff_omega
        ws += [wc, wc * (1 + 1e-9), wc * (1 - 1e-9), 0.5 * wc, 1.5 * wc]
    else:
        ws += [10.0 * bp[0], 100.0 * bp[0]]
    return np.array(ws)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_basis_solves_the_field_equations(name: str, theory: str) -> None:
    mpmath.mp.dps = 50
    mem = member(LINKS[name], theory)
    scales = mem.state_scales[:, None]
    worst = 0.0
    for w in _test_frequencies(mem):
        wn = wavenumbers(mem, np.array([w]))
        k_max = max(math.sqrt(abs(wn.mu_minus[0])), w / mem.wave_speed, 1e-12)
        step = min(mem.L / 4, 0.5 / k_max)
        x0 = 0.37 * mem.L
        st = member_states(mem, None, np.array([w]), np.array([x0, x0 + step]))[0]
        phi = mpmath.expm(_a_matrix(mem, w) * step)
        predicted = np.array((phi * mpmath.matrix(st[0].tolist())).tolist(), dtype=float)
        size = np.maximum(np.abs(st[0] / scales).max(0), np.abs(st[1] / scales).max(0))
        # an end-decaying exponential far from its end underflows into subnormals, where
        # relative precision is gone but its absolute contribution is nil
        live = size > UNDERFLOW
        err = (np.abs((predicted - st[1]) / scales).max(0)[live] / size[live]).max()
        worst = max(worst, err)
    assert worst < FIELD_RTOL


@pytest.mark.parametrize("theory", ("timoshenko", "euler-bernoulli"))
@pytest.mark.parametrize("name", sorted(LINKS))
def test_end_state_space_is_continuous_across_regimes(name: str, theory: str) -> None:
    """The space spanned by the end states (y(0), y(L)) of all solutions does not depend on
    the basis, so it must not jump where the basis does."""
    mem = member(LINKS[name], theory)
    scales = np.tile(mem.state_scales, 2)[:, None]
    for b in regime_breakpoints(mem):
        before, after = regime(mem, np.array([b * (1 - 1e-9), b * (1 + 1e-9)]))
        assert before != after
        ends = []
        for label in (before, after):
            st = member_states(mem, None, np.array([b]), np.array([0.0, mem.L]), basis=label)
            ends.append(np.vstack([st[0, 0], st[0, 1]]) / scales)
        assert subspace_angles(ends[0], ends[1]).max() < SUBSPACE_ATOL


def test_regimes_cover_cutoff_and_low_frequency() -> None:
    """Timoshenko below, at and above the cut-off; all three bases are exercised."""
    mem = member(LINKS["slender"], "timoshenko")
    wc = mem.cutoff_omega
    labels = regime(mem, np.array([1.0, 1e4, wc, 2 * wc]))
    assert list(labels) == [0, 2, 1, 2]
    # E-B has no cut-off and no hybrid regime
    eb = member(LINKS["slender"], "euler-bernoulli")
    assert set(regime(eb, np.geomspace(1e-3, 1e9, 50))) == {0, 2}
    assert TAU < Z2_HYBRID


def test_axial_strain_energy_closed_form() -> None:
    """U = L cos(kappa x / L) has N = -E S kappa sin(kappa x/L), so the axial energy is
    E S kappa^2 / 2 * (L/2 - L sin(2 kappa) / (4 kappa))."""
    mem = member(LINKS["box"], "euler-bernoulli")
    omega = 3.3 * mem.wave_speed / mem.L
    kappa = omega * mem.L / mem.wave_speed
    axial, flex = strain_energies(mem, omega, np.array([1.0, 0, 0, 0, 0, 0]))
    expected = 0.5 * mem.ES * kappa**2 * (mem.L / 2 - mem.L * math.sin(2 * kappa) / (4 * kappa))
    assert axial == pytest.approx(expected, rel=1e-13)
    assert flex == 0.0


def test_inextensible_axial_basis_is_rigid() -> None:
    mem = member(LINKS["box"], "inextensible")
    x = np.linspace(0, mem.L, 7)
    st = member_states(mem, None, np.array([123.0]), x)[0]
    np.testing.assert_array_equal(st[:, 0, 0], mem.L)  # U constant along the link
    np.testing.assert_allclose(st[:, 3, 0], -(123.0**2) * mem.rhoS * mem.L * x, rtol=1e-15)
    axial, _ = strain_energies(mem, 123.0, np.ones(6))
    assert axial == 0.0


def test_rejects_negative_frequency() -> None:
    with pytest.raises(ValueError, match="omega"):
        member_states(LINKS["box"], "timoshenko", np.array([-1.0]), np.array([0.0]))


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_low_regime_across_the_whole_link(name: str, theory: str) -> None:
    """The low regime (0) propagated from x = 0 to x = L in one step, against mpmath's
    exponential of the field equations at 50 digits, at frequencies through the regime."""
    mpmath.mp.dps = 50
    mem = member(LINKS[name], theory)
    top = regime_breakpoints(mem)[0]
    omega = np.concatenate([[0.0, 1e-6 * top], np.geomspace(1e-3 * top, top * (1 - 1e-9), 12)])
    assert np.all(regime(mem, omega) == 0)
    scales = mem.state_scales[:, None]
    worst = 0.0
    for w in omega:
        st = member_states(mem, None, np.array([w]), np.array([0.0, mem.L]))[0]
        phi = mpmath.expm(_a_matrix(mem, w) * mem.L)
        predicted = np.array((phi * mpmath.matrix(st[0].tolist())).tolist(), dtype=float)
        size = np.abs(st[1] / scales).max(0)
        worst = max(worst, (np.abs((predicted - st[1]) / scales).max(0) / size).max())
    assert worst < LOW_RTOL


@pytest.mark.parametrize("theory", THEORIES)
def test_all_members_at_once_equal_one_at_a_time(theory: str) -> None:
    """basis_states over every link, frequency and station in one call, and end_states,
    against member_states of each link alone (frequencies through every regime)."""
    links = [LINKS[k] for k in sorted(LINKS)]
    table = member_table(links, theory)
    omega = np.unique(np.concatenate([_test_frequencies(member(k, theory)) for k in links]))
    x = table.L[:, None] * np.linspace(0.0, 1.0, 5)[None, :]
    together = basis_states(table, omega, x).states
    ends = end_states(table, omega)
    for i, link in enumerate(links):
        alone = member_states(link, theory, omega, x[i])
        scale = np.abs(alone).max(axis=(1, 2), keepdims=True) + 1e-300
        assert np.abs((together[:, i] - alone) / scale).max() <= BATCH_RTOL
        alone_ends = member_states(link, theory, omega, [0.0, link.length])
        scale = np.abs(alone_ends).max(axis=(1, 2), keepdims=True) + 1e-300
        assert np.abs((ends[:, i] - alone_ends) / scale).max() <= BATCH_RTOL


def test_batched_expm_against_closed_forms() -> None:
    """exp of a nilpotent matrix is its finite Taylor series; exp(diag) is diag(exp); a
    rotation generator gives cos and sin; one stack mixing norms 0 to 1e3 (own scalings)."""
    a = np.zeros((4, 4, 4))
    a[0] = np.diag([1.0, 2.0, 3.0], k=1) * 3.0
    a[1] = np.diag([-2.0, 0.5, 4.0, -7.0])
    a[2, 0, 1], a[2, 1, 0] = 700.0, -700.0
    e = expm_batch(a)
    series = np.eye(4) + a[0] + a[0] @ a[0] / 2 + a[0] @ a[0] @ a[0] / 6
    np.testing.assert_allclose(e[0], series, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(np.diag(e[1]), np.exp(np.diag(a[1])), rtol=1e-14)
    rot = np.array([[math.cos(700.0), math.sin(700.0)], [-math.sin(700.0), math.cos(700.0)]])
    np.testing.assert_allclose(e[2, :2, :2], rot, atol=1e-12)
    np.testing.assert_allclose(e[3], np.eye(4), rtol=0.0, atol=1e-15)


#: 1e20 degrees modulo a turn (1e20 is exact in binary64): 10^3 = 1000 = 280 (mod 360) and
#: 280 * 10 = 2800 = 280 (mod 360), so 10^n = 280 (mod 360) for every n >= 3.
HUGE_ANGLE_DEG, HUGE_ANGLE_MOD_360 = 1e20, 280.0
#: The same arm in the same posture, its angle given two ways that reduce to the same double:
#: the same matrices, the same roots to the refinement's few ulps.
SAME_POSTURE_RTOL = 1e-12


def test_huge_angles_keep_their_value_modulo_a_turn() -> None:
    c, s = exact_cos_sin_deg(np.array([HUGE_ANGLE_DEG, -HUGE_ANGLE_DEG, 3.6e21]))
    rad = math.radians(HUGE_ANGLE_MOD_360)
    np.testing.assert_array_equal(c[:2], [math.cos(rad), math.cos(rad)])
    np.testing.assert_array_equal(s[:2], [math.sin(rad), -math.sin(rad)])
    # 3.6e21 = 360 * 1e19 (exact in binary64) is a whole number of turns: exactly straight
    assert (c[2], s[2]) == (1.0, 0.0)


@pytest.mark.parametrize("method", ["dynamic-stiffness", "paper"])
def test_a_sweep_at_1e20_degrees_is_the_sweep_at_280(method) -> None:
    """Every angle enters modulo a turn, also in the sum of the joint angles along the chain
    (a raw sum 1e20 + 30 has lost the 30)."""
    link = Link(length=1.0, material=STEEL, section=Rectangle(width=0.02, thickness=0.01))
    three = Manipulator(name="three", links=(link,) * 3, joints=(Joint(),) * 3)
    huge = [[HUGE_ANGLE_DEG, 30.0], [HUGE_ANGLE_DEG, HUGE_ANGLE_DEG], [30.0, HUGE_ANGLE_DEG]]
    reduced = [[HUGE_ANGLE_MOD_360, 30.0], [HUGE_ANGLE_MOD_360] * 2, [30.0, HUGE_ANGLE_MOD_360]]
    got = analytic.sweep(three, huge, modes=4, method=method)
    want = analytic.sweep(three, reduced, modes=4, method=method)
    np.testing.assert_allclose(got, want, rtol=SAME_POSTURE_RTOL, atol=0.0)
    two = Manipulator(name="two", links=(link,) * 2, joints=(Joint(),) * 2)
    np.testing.assert_allclose(
        analytic.sweep(two, [[HUGE_ANGLE_DEG]], modes=4, method=method),
        analytic.sweep(two, [[HUGE_ANGLE_MOD_360]], modes=4, method=method),
        rtol=SAME_POSTURE_RTOL,
        atol=0.0,
    )
