"""The paper's method itself: its characteristic matrix and its root search.

The closed forms and invariances that any exact method must meet are in
test_exact_closed_forms.py and test_exact_properties.py; here are the checks that only make
sense for this method: the block structure of M(omega) and the robustness of the root search
(a finer grid finds the same roots, a straight arm searched as one determinant finds what its
decoupled axial and bending parts find, a constructed exact double root comes out twice with
two vectors).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import analytic
from analytic.member.basis import member_states
from analytic.paper import natural_modes
from analytic.paper.matrix import characteristic_matrix
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case

CASES = Path(__file__).resolve().parents[2] / "cases"

#: Two searches for the same roots (another grid, another determinant): the roots are refined
#: to a few ulps either way.
SAME_ROOTS_RTOL = 1e-12

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
ALUMINIUM = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")


def _two_link(slenderness: float, angle: float) -> Manipulator:
    h = 0.8 / slenderness
    sec = Rectangle(width=h, thickness=h)
    return Manipulator(
        name="two-link",
        links=(
            Link(length=0.8, material=STEEL, section=sec, tip_mass=2.0, tip_inertia=1e-3),
            Link(length=0.6, material=STEEL, section=sec, tip_mass=0.5, tip_inertia=2e-4),
        ),
        joints=(Joint(), Joint(angle_deg=angle)),
    )


# --------------------------------------------------------------------------------------------
# The matrix
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("omega", [-1.0, math.inf, math.nan, [[1.0, 2.0]]])
def test_characteristic_matrix_refuses_what_is_not_a_frequency(omega) -> None:
    """The same check of omega as the dynamic-stiffness method's assembly."""
    case = load_case(CASES / "two_link_paper.toml")
    with pytest.raises(ValueError, match="omega must be finite circular frequencies >= 0"):
        characteristic_matrix(case, "timoshenko", omega)


def test_characteristic_matrix_is_block_bidiagonal_and_vectorised() -> None:
    """3 x 6 base block on link 1, 6 x 12 joint blocks on links i - 1, i, 3 x 6 end block on
    link n; one call over many frequencies equals calls one by one."""
    case = load_case(CASES / "three_link_industrial.toml")
    omega = np.array([0.0, 10.0, 3e3, 5.3e4, 2e5])
    m = characteristic_matrix(case, "timoshenko", omega)
    assert m.shape == (5, 18, 18)
    pattern = np.zeros((18, 18), dtype=bool)
    pattern[0:3, 0:6] = True
    pattern[3:9, 0:12] = True
    pattern[9:15, 6:18] = True
    pattern[15:18, 12:18] = True
    assert not np.any(m[:, ~pattern])
    for k, w in enumerate(omega):
        np.testing.assert_array_equal(characteristic_matrix(case, "timoshenko", w)[0], m[k])


def test_characteristic_matrix_rows_are_the_section_conditions() -> None:
    """Assembled from analytic.member.basis.member_states by hand for a two-link arm: the base row
    V_1(0) / L_1, the elbow's transverse force balance and the tip moment balance."""
    case = _two_link(50.0, 30.0)
    omega = 777.0
    m = characteristic_matrix(case, "timoshenko", omega)[0]
    l1, l2 = case.links
    s1 = member_states(l1, "timoshenko", omega, [0.0, l1.length])[0]
    s2 = member_states(l2, "timoshenko", omega, [0.0, l2.length])[0]
    V, PSI, N, T, M = 1, 2, 3, 4, 5
    np.testing.assert_allclose(m[1, :6], s1[0, V] / l1.length, rtol=1e-15)
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    f_r = math.sqrt(l1.EI / l1.length**2 * l2.EI / l2.length**2)
    prev = (s1[1, T] - omega**2 * l1.tip_mass * s1[1, V]) / f_r
    cur = -(s * s2[0, N] + c * s2[0, T]) / f_r
    np.testing.assert_allclose(m[3 + 3, :6], prev, rtol=1e-14)
    np.testing.assert_allclose(m[3 + 3, 6:], cur, rtol=1e-14, atol=1e-14 * np.abs(cur).max())
    f2 = l2.EI / l2.length**2
    tip = (s2[1, M] - omega**2 * l2.tip_inertia * s2[1, PSI]) / (f2 * l2.length)
    np.testing.assert_allclose(m[11, 6:], tip, rtol=1e-14)


def test_elastic_joint_rows_tend_to_the_rigid_rows() -> None:
    """The elastic rotation row (M_i(0) - k (Psi_i(0) - Psi_{i-1}(L))) / (F L + k) tends to
    the rigid one, up to sign, as k grows; the shoulder's likewise."""
    case = _two_link(50.0, 60.0)
    omega = np.array([50.0, 900.0])
    rigid = characteristic_matrix(case, "euler-bernoulli", omega)
    for joint in (1, 2):
        row = 2 if joint == 1 else 3 + 4
        stiff = case.with_joint_stiffness(joint, 1e16)
        elastic = characteristic_matrix(stiff, "euler-bernoulli", omega)
        np.testing.assert_allclose(-elastic[:, row], rigid[:, row], atol=1e-9)
        others = np.setdiff1d(np.arange(12), [row])
        np.testing.assert_array_equal(elastic[:, others], rigid[:, others])


# --------------------------------------------------------------------------------------------
# The search
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("slenderness", [2.0, 2000.0])
@pytest.mark.parametrize("theory", ("timoshenko", "inextensible"))
def test_finer_grid_finds_the_same_fifty_roots(slenderness: float, theory: str) -> None:
    """Three times the grid density changes nothing: no root of the first 50 hid between the
    default grid points (two-link arm at 45 degrees, L/h = 2 and 2000)."""
    case = _two_link(slenderness, 45.0)
    a = natural_modes(case, theory=theory, modes=50)
    b = natural_modes(case, theory=theory, modes=50, oversampling=3.0)
    assert np.all(np.diff(a.omega) > 0)
    np.testing.assert_allclose(a.omega, b.omega, rtol=SAME_ROOTS_RTOL)
    assert max(a.details["residuals"]) < 1e-12


@pytest.mark.parametrize("theory", ("timoshenko", "euler-bernoulli"))
@pytest.mark.parametrize("angle", [0.0, 180.0])
def test_straight_arm_as_one_determinant(theory: str, angle: float) -> None:
    """A collinear (or folded) arm's axial and bending frequencies interleave, often closer
    than a grid cell: searched as one determinant (no sign change between two close roots
    of different kinds) the close-pair search must find what the separate axial and bending
    determinants find."""
    h = 0.1
    sec = Rectangle(width=h, thickness=h)
    case = Manipulator(
        name="straight",
        links=(
            Link(length=0.5, material=STEEL, section=sec, tip_mass=30.0, tip_inertia=0.1),
            Link(length=0.9, material=ALUMINIUM, section=sec, tip_mass=8.0, tip_inertia=0.02),
        ),
        joints=(Joint(), Joint(angle_deg=angle, stiffness=3e6)),
    )
    split = natural_modes(case, theory=theory, modes=40)
    whole = natural_modes(case, theory=theory, modes=40, decouple=False)
    assert split.details["decoupled"] and not whole.details["decoupled"]
    np.testing.assert_allclose(whole.omega, split.omega, rtol=SAME_ROOTS_RTOL)


def _coincident_cantilever() -> tuple[Manipulator, float]:
    """An Euler-Bernoulli cantilever whose first axial frequency pi c / (2 L) equals its third
    bending one b_3^2 / L^2 sqrt(E I / (rho S)) = b_3^2 c h / (L^2 sqrt 12): h = pi sqrt(12)
    L / (2 b_3^2), b_3 the third root of 1 + cos b cosh b = 0."""
    b3 = brentq(lambda b: math.cos(b) + 1.0 / math.cosh(b), 7.0, 8.5, xtol=1e-15, rtol=1e-15)
    length = 1.0
    h = math.pi * math.sqrt(12.0) * length / (2.0 * b3**2)
    link = Link(length=length, material=STEEL, section=Rectangle(width=0.05, thickness=h))
    omega = math.pi * STEEL.wave_speed / (2.0 * length)
    return Manipulator(name="coincident", links=(link,), joints=(Joint(),)), omega


@pytest.mark.parametrize("decouple", [True, False])
def test_exact_double_root_has_two_vectors(decouple: bool) -> None:
    """Coincident axial and bending frequencies: the root comes out twice (multiplicity 2),
    with two independent null vectors, one axial and one bending, whichever way it is
    searched (decoupled: one root of each determinant; as one determinant: a double zero
    without a sign change, found by the close-pair search)."""
    case, omega = _coincident_cantilever()
    found = natural_modes(case, theory="euler-bernoulli", modes=5, decouple=decouple)
    j = np.flatnonzero(np.abs(found.omega / omega - 1) < 1e-9)
    assert j.size == 2, found.omega
    assert found.details["multiplicities"][j[0]] == 2
    c = found.coefficients[j, 0, :]
    # one mode purely axial (basis 0, 1), the other purely bending (basis 2..5), up to the
    # mixing that a double null space allows: together they span both kinds
    axial_part = np.linalg.norm(c[:, :2], axis=1)
    bending_part = np.linalg.norm(c[:, 2:], axis=1)
    gram = np.column_stack([axial_part, bending_part])
    assert abs(np.linalg.det(gram)) > 0.1
    m = characteristic_matrix(case, "euler-bernoulli", found.omega[j])
    for k in range(2):
        res = np.linalg.norm(m[k] @ c[k]) / (np.linalg.norm(m[k], 2) * np.linalg.norm(c[k]))
        assert res < 1e-10


def test_rigid_body_modes_are_exactly_zero() -> None:
    """A pinned shoulder and a pinned elbow: two 0 Hz modes, exactly 0.0, whose vectors are
    rigid rotations (the characteristic matrix at 0 annihilates them)."""
    case = _two_link(100.0, 40.0).with_joint_stiffness(1, 0.0).with_joint_stiffness(2, 0.0)
    found = natural_modes(case, theory="timoshenko", modes=6)
    assert list(found.omega[:2]) == [0.0, 0.0]
    assert np.all(found.omega[2:] > 0)
    m = characteristic_matrix(case, "timoshenko", 0.0)[0]
    for c in found.coefficients[:2].reshape(2, -1):
        assert np.linalg.norm(m @ c) < 1e-12 * np.linalg.norm(m, 2) * np.linalg.norm(c)
    assert found.details["lowest_root_bound_rad_s"] <= found.omega[2]


#: ||M(0) c|| / (||M(0)||_2 ||c||) of the kinematic rigid-body coefficients, and their
#: end displacements against the rigid rotation computed from the global joint positions:
#: rounding of 6 x 6 solves and of a short chain of products, far above the ulps measured
#: (residuals ~1e-22 .. 1e-16, displacements ~1e-16).
RIGID_RTOL = 1e-12


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("angles", [(0.0, 0.0), (180.0, 0.0), (37.0, -121.0)])
def test_rigid_body_coefficients_are_rotations_about_the_pins(theory, angles) -> None:
    """A three-link arm pinned at the shoulder and both elbows: each kinematic vector is
    annihilated by M(0), and at every link's tip it is the rigid rotation about its pin,
    (U, V, Psi) = (-(r . n_i), r . e_i, 1) with r the tip's position from the pin (global
    positions of Manipulator.joint_positions, e_i and n_i the link's axis and normal), 0 on
    the links before the pin."""
    from analytic.member.constants import member
    from analytic.paper.matrix import make_plan, rigid_body_coefficients

    case = load_case(CASES / "three_link_industrial.toml").with_angles(list(angles))
    for j in (1, 2, 3):
        case = case.with_joint_stiffness(j, 0.0)
    plan = make_plan(case, theory)
    c = rigid_body_coefficients(plan)
    assert c.shape == (3, 18)
    m0 = characteristic_matrix(case, theory, 0.0)[0]
    res = np.linalg.norm(c @ m0.T, axis=1) / (np.linalg.norm(m0, 2) * np.linalg.norm(c, axis=1))
    assert np.all(res < RIGID_RTOL), res
    pos, phi = case.joint_positions, case.absolute_angles
    for i, link in enumerate(case.links):
        mem = member(link, theory)
        tip = member_states(mem, None, 0.0, link.length)
        e = np.array([math.cos(phi[i]), math.sin(phi[i])])
        nrm = np.array([-e[1], e[0]])
        for pin in range(3):
            state = tip[0, 0] @ c[pin, 6 * i : 6 * i + 6]
            r = pos[i + 1] - pos[pin]
            want = [-(r @ nrm), r @ e, 1.0] if i >= pin else [0.0, 0.0, 0.0]
            # lengths against the arm's, forces against the link's scale E I / L^2
            length, force = case.total_length, mem.force_scale
            np.testing.assert_allclose(
                state[:3] / [length, length, 1.0],
                np.array(want) / [length, length, 1.0],
                rtol=0,
                atol=RIGID_RTOL,
            )
            np.testing.assert_allclose(state[3:5] / force, 0.0, atol=RIGID_RTOL)
            np.testing.assert_allclose(state[5] / (force * length), 0.0, atol=RIGID_RTOL)


#: log |det| of the banded and the dense LU of one matrix: the same pivots, rounding apart.
BANDED_LOGDET_ATOL = 1e-9


def test_long_chains_take_det_from_the_banded_lu_without_underflow() -> None:
    """From BANDED_ORDER rows on, det comes from the banded LU: the same sign and log |det|
    as numpy's dense LU (a 20-link chain, 120 rows, at frequencies across its first modes);
    and a det whose log is -2300 (far below the smallest double) comes out finite and
    signed once scaled by 2^scale, as the root search does for long chains (log det about
    -1000 for 200 links, where it used to underflow to 0 and lose every sign change)."""
    from analytic.paper.matrix import make_plan
    from analytic.paper.roots import (
        BANDED_ORDER,
        _equilibrate,
        _raw,
        _signed_det,
        _slogdet,
        _Stats,
    )

    case = load_case(CASES / "three_link_industrial.toml")
    links = tuple(case.links[i % 3] for i in range(20))
    joints = (case.joints[0], *(Joint(angle_deg=20.0 * (-1) ** i) for i in range(19)))
    chain = Manipulator(name="20 links", links=links, joints=joints)
    plan = make_plan(chain, "timoshenko")
    assert plan.size >= BANDED_ORDER
    omega = np.geomspace(0.1, 300.0, 7)
    mc, _ = _raw(plan, omega, plan.interval_of(omega), _Stats())
    me, _ = _equilibrate(mc)
    sign, logdet = _slogdet(me)
    s_dense, l_dense = np.linalg.slogdet(me)
    np.testing.assert_array_equal(sign, s_dense)
    np.testing.assert_allclose(logdet, l_dense, rtol=0, atol=BANDED_LOGDET_ATOL)
    # a tiny det: 200 x 200 bidiagonal, diagonal 1e-5 (log det = -2302.6), one sign flip
    tiny = (np.diag(np.full(200, 1e-5)) + np.diag(np.full(199, 0.3), 1))[None]
    tiny[0, 0, 0] = -1e-5
    assert _signed_det(tiny)[0] == 0.0  # what an unscaled det gives
    scale = round(200 * math.log2(1e-5))
    value = _signed_det(tiny, scale)[0]
    assert value < 0 and math.isclose(math.log(-value) + scale * math.log(2), 200 * math.log(1e-5))


def test_long_chains_search_with_banded_operations_find_the_same_roots(monkeypatch) -> None:
    """A 20-link chain (120 rows, above BANDED_ORDER): the search with the banded LU and the
    Arnoldi pencil predictions (analytic.paper.roots._banded_pencil) finds the roots the
    dense determinants and eigenvalues find (3.3e-15 apart measured; SAME_ROOTS_RTOL)."""
    import analytic.paper.roots as roots

    case = load_case(CASES / "three_link_industrial.toml")
    links = tuple(case.links[i % 3] for i in range(20))
    joints = (case.joints[0], *(Joint(angle_deg=20.0 * (-1) ** i) for i in range(19)))
    chain = Manipulator(name="20 links", links=links, joints=joints)
    from analytic.paper.matrix import make_plan

    # the local models' predicted roots within reach of each node, both ways
    plan = make_plan(chain, "timoshenko")
    w = np.geomspace(1.0, 300.0, 16)
    iv = plan.interval_of(w)
    mc, size = roots._raw(plan, w, iv, roots._Stats())
    reach = np.maximum(np.r_[0.0, np.diff(w)], np.r_[np.diff(w), 0.0])

    def near(pred: np.ndarray) -> list[np.ndarray]:
        keep = np.isfinite(pred) & (np.abs(pred - w[:, None]) <= 0.999 * reach[:, None])
        return [np.sort_complex(p[k]) for p, k in zip(pred, keep, strict=True)]

    fast = near(roots._predict(w, iv, mc, size))
    banded = analytic.natural_modes(chain, theory="timoshenko", modes=8, method="paper")
    monkeypatch.setattr(roots, "BANDED_ORDER", 10**9)
    slow = near(roots._predict(w, iv, mc, size))
    assert sum(p.size for p in slow) > 0
    for a, b, h in zip(fast, slow, reach, strict=True):
        assert a.size == b.size
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * h)
    dense = analytic.natural_modes(chain, theory="timoshenko", modes=8, method="paper")
    np.testing.assert_allclose(banded.omega, dense.omega, rtol=SAME_ROOTS_RTOL)


def test_lower_bound_is_below_the_lowest_root() -> None:
    """The scan starts at a proven lower bound (1 / sum 1 / lambda_j): below the first root,
    and not far below it for a cantilever (sum 1 / beta_j^4 is 97 % the first term)."""
    case = load_case(CASES / "cantilever_slender.toml")
    found = natural_modes(case, theory="euler-bernoulli", modes=3)
    bound = found.details["lowest_root_bound_rad_s"]
    assert 0.95 * found.omega[0] < bound < found.omega[0]


def _soft_link_under_heavy_ones() -> Manipulator:
    """A thin link (L/h = 437) carrying two thick ones (L/h = 5 and 11) behind a pin, a
    stiff spring (1.8e9 N m/rad) at the last joint: the matrix near 0 is conditioned about
    1e11 / (lambda / lambda_1), which swamped the old secant's step of 1e-5 lambda_1."""

    def link(length: float, thickness: float, m: float = 0.0, j: float = 0.0) -> Link:
        sec = Rectangle(width=0.03, thickness=thickness)
        return Link(length=length, material=ALUMINIUM, section=sec, tip_mass=m, tip_inertia=j)

    links = (
        link(0.8069, 0.02245, 0.951, 4.27e-4),
        link(0.7623, 0.001744),
        link(0.3791, 0.07957, 0.1769, 4.60e-3),
        link(0.8022, 0.07043),
    )
    joints = (
        Joint(),
        Joint(angle_deg=-90.0, stiffness=7.18e4),
        Joint(angle_deg=-90.0, stiffness=0.0),
        Joint(angle_deg=143.1, stiffness=1.83e9),
    )
    return Manipulator(name="soft link, heavy links", links=links, joints=joints)


@pytest.mark.parametrize("theory", THEORIES)
def test_lower_bound_survives_an_ill_conditioned_matrix(theory: str) -> None:
    """The bound's secant is taken with its rounding (N cond eps of log |det| at each point)
    added to the slope: still below the first elastic root, 1.076 rad/s here (the count J of
    the dynamic-stiffness method puts exactly one root, the pin's, below 1.07 rad/s and two
    below 1.08), which the old bound (1.079 rad/s) started the scan above and so missed."""
    from analytic.dynamic_stiffness.bordered import count

    case = _soft_link_under_heavy_ones()
    np.testing.assert_array_equal(count(case, theory, np.array([1.07, 1.08])), [1, 2])
    found = natural_modes(case, theory=theory, modes=4)
    assert found.omega[0] == 0.0
    assert found.details["lowest_root_bound_rad_s"] <= found.omega[1]
    assert 1.07 < found.omega[1] < 1.08


def test_soft_joint_mode_far_below_the_links() -> None:
    """A soft shoulder spring puts a mode 1e-3 of the links' own frequencies; it is found
    (the scan begins below it), and the first modes agree with a finer grid."""
    case = load_case(CASES / "three_link_industrial.toml").with_joint_stiffness(1, 1e2)
    a = natural_modes(case, theory="timoshenko", modes=8)
    b = natural_modes(case, theory="timoshenko", modes=8, oversampling=3.0)
    assert a.omega[0] < 1.0
    np.testing.assert_allclose(a.omega, b.omega, rtol=SAME_ROOTS_RTOL)


def test_arguments_are_checked() -> None:
    case = load_case(CASES / "cantilever_slender.toml")
    with pytest.raises(ValueError, match="modes"):
        natural_modes(case, theory="timoshenko", modes=0)
    with pytest.raises(ValueError, match="theory"):
        natural_modes(case, theory="rayleigh", modes=3)
    with pytest.raises(ValueError, match="oversampling"):
        natural_modes(case, theory="timoshenko", modes=3, oversampling=0.0)
    with pytest.raises(ValueError, match="decouple"):
        natural_modes(case, theory="timoshenko", modes=3, decouple="yes")


def test_no_root_refined_twice_on_four_identical_inextensible_links() -> None:
    """A suspect window that reaches past the scanned cells: the cells it covers, examined
    on the next extension, are its zoom's. They used to add their sign change as a second
    event, and the one root at 340.479 rad/s came out twice (found in 1 of 6000 random arms;
    the dynamic-stiffness count and fem at 128 el/link agree on one root)."""
    from analytic.dynamic_stiffness.bordered import count

    def link(m: float, j: float) -> Link:
        sec = Rectangle(width=0.03, thickness=0.0013084623415703014)
        return Link(
            length=0.836046255359389, material=ALUMINIUM, section=sec, tip_mass=m, tip_inertia=j
        )

    arm = Manipulator(
        name="four identical links",
        links=(
            link(0.1816147073078891, 0.00958215931422966),
            link(0.1527034899813389, 0.002804955357875113),
            link(0.0, 0.0),
            link(0.17777445789007054, 0.006897140893774075),
        ),
        joints=(
            Joint(),
            Joint(angle_deg=90.0, stiffness=12813198.225150747),
            Joint(angle_deg=-159.84766716405366),
            Joint(angle_deg=-90.0),
        ),
    )
    # one root between 340 and 341 rad/s, by the count
    np.testing.assert_array_equal(count(arm, "inextensible", np.array([340.0, 341.0])), [18, 19])
    found = natural_modes(arm, theory="inextensible", modes=20)
    assert found.omega[19] > 341.0
