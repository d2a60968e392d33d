"""The seed paper's exact method: the block characteristic matrix M(omega) and its roots.

With the six basis coefficients of every link (:func:`analytic.member.basis.member_states`) as
unknowns, the section conditions of ``docs/FORMULATION.md`` are 6 n linear homogeneous
equations M(omega) c = 0. :func:`characteristic_matrix` assembles M block by block for any n:

- rows 0..2, the base O_1 (a 3 x 6 block on link 1): U_1(0) / L_1, V_1(0) / L_1 and, for a
  rigid shoulder, Psi_1(0); for a shoulder spring k_1, (M_1(0) - k_1 Psi_1(0)) / (F_1 L_1 + k_1),
  which is the rigid row's limit for k_1 -> inf and M_1(0) = 0 (a pin) for k_1 = 0;
- rows 3 + 6 (i - 2) .. 8 + 6 (i - 2), joint O_i (a pair of 6 x 6 blocks on links i - 1 and i):
  the two displacement continuities (divided by a reference length L_r), the two force balances
  with the body M_{i-1} (divided by a reference force F_r), the rotation condition (rigid:
  Psi_i(0) - Psi_{i-1}(L); elastic: (M_i(0) - k_i (Psi_i(0) - Psi_{i-1}(L))) / (F_r L_r + k_i)) and
  the moment balance with the body J_{i-1}, M_{i-1}(L) - omega^2 J Psi_{i-1}(L) - M_i(0) (divided
  by F_r L_r; for an elastic joint this is the paper's spring row minus the rotation row, which
  leaves the determinant unchanged);
- the last three rows, the end effector (a 3 x 6 block on link n): the force and moment balances
  with the payload M_n, J_n.

Columns 6 (i - 1) .. 6 i - 1 hold link i's basis functions in the order of
:func:`analytic.member.basis.member_states` (0, 1 axial; 2..5 bending). F = E I / L^2 of the link,
and L_r, F_r are the geometric means of the two links' values at a joint. All rows are then
dimensionless and of order one for unit basis functions.

:func:`natural_modes` finds every root of det M(omega) below the requested one (see
:mod:`analytic.paper.roots` for how none is missed) and the null vectors of M at the roots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analytic.member.basis import basis_states
from analytic.member.constants import (
    Member,
    MemberTable,
    check_shear,
    exact_cos_sin_deg,
    member,
    member_table,
)
from analytic.member.wavenumbers import regime, regime_breakpoints
from analytic.request import check_omega
from flexmodes.model import Manipulator, check_theory

__all__ = ["characteristic_matrix"]

_U, _V, _PSI, _N, _T, _M = range(6)

#: A Timoshenko link whose shear parameter E I / (k G S L^2) exceeds this (a link shorter
#: than about 2e-5 of its depth) is refused: the columns of its basis in the characteristic
#: matrix lose about eps (sigma / 2e10)^2, an error smooth in frequency that no probe of the
#: determinant sees (measured against mpmath roots, three 20 x 10 mm steel links, the middle
#: one 1e-8, 1e-9, 1e-10 m long: 4e-12, 6.5e-8, 2.7e-4 while the roots' brackets were 1e-12).
MAX_SHEAR = 1e10


@dataclass(frozen=True)
class Plan:
    """Everything about a manipulator and theory that does not depend on omega.

    Attributes
    ----------
    n : int
        Number of links.
    members : tuple of Member
        The constants of each link.
    distinct : tuple of Member
        The different members (identical links share their basis evaluations).
    which : tuple of int
        Index into ``distinct`` of each link.
    cos, sin : tuple of float
        cos and sin of theta_i of each joint i = 2..n (index 0 is joint 2).
    stiffness : tuple of (float or None)
        k_T of each joint (index 0 the shoulder); None is rigid.
    tip_mass, tip_inertia : tuple of float
        M_i (kg), J_i (kg m^2) of each link's tip body.
    breakpoints : ndarray, shape (K,)
        Every link's regime breakpoints, rad/s, ascending, distinct.
    labels : ndarray of int, shape (K + 1, n)
        The bending basis (:func:`analytic.member.wavenumbers.regime`) of each link in each interval
        between consecutive breakpoints (interval 0 is [0, breakpoints[0]]).
    decoupled : bool
        True when every joint angle theta_2..theta_n is a multiple of 180 degrees: axial and
        bending equations then decouple exactly.
    n_pins : int
        Joints of stiffness 0 (each a 0 Hz rigid-body mode).
    table : MemberTable
        The distinct members, for :func:`analytic.member.basis.basis_states`.
    distinct_labels : ndarray of int, shape (K + 1, len(distinct))
        ``labels`` of the first link of each distinct member.
    """

    n: int
    members: tuple[Member, ...]
    distinct: tuple[Member, ...]
    which: tuple[int, ...]
    cos: tuple[float, ...]
    sin: tuple[float, ...]
    stiffness: tuple[float | None, ...]
    tip_mass: tuple[float, ...]
    tip_inertia: tuple[float, ...]
    breakpoints: np.ndarray
    labels: np.ndarray
    decoupled: bool
    n_pins: int
    table: MemberTable
    distinct_labels: np.ndarray

    @property
    def size(self) -> int:
        """Order 6 n of the characteristic matrix."""
        return 6 * self.n

    def interval_of(self, omega: np.ndarray) -> np.ndarray:
        """Index of the regime interval of each frequency (breakpoints belong to the lower)."""
        return np.searchsorted(self.breakpoints, np.asarray(omega, dtype=float), side="left")

    def axial_rows_cols(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of the axial equations and unknowns (meaningful when decoupled)."""
        n = self.n
        rows = [0] + [3 + 6 * j + r for j in range(n - 1) for r in (0, 2)] + [6 * n - 3]
        cols = [6 * i + b for i in range(n) for b in (0, 1)]
        return np.array(rows), np.array(cols)


def make_plan(manipulator: Manipulator, theory: str) -> Plan:
    """The omega-independent data of ``manipulator`` under ``theory``."""
    check_theory(theory)
    members = tuple(member(link, theory) for link in manipulator.links)
    check_shear(
        member_table(members, None),
        MAX_SHEAR,
        "paper",
        "the dynamic-stiffness method serves it",
    )
    distinct: list[Member] = []
    which = []
    for mem in members:
        if mem not in distinct:
            distinct.append(mem)
        which.append(distinct.index(mem))
    # exact zeros keep the axial and bending equations of a straight (or folded) arm exactly
    # decoupled, which the root finder relies on to separate coincident roots
    cos, sin = exact_cos_sin_deg(np.array([j.angle_deg for j in manipulator.joints[1:]]))
    bps = np.unique(np.concatenate([regime_breakpoints(m) for m in distinct]))
    # sample each interval strictly inside to read off its (constant) regime labels
    edges = np.concatenate([[0.0], bps, [2.0 * bps[-1] if bps.size else 1.0]])
    mids = 0.5 * (edges[:-1] + edges[1:])
    labels = np.stack([regime(mem, mids) for mem in members], axis=1).astype(int)
    decoupled = bool(np.all(sin == 0.0))
    return Plan(
        n=manipulator.n_links,
        members=members,
        distinct=tuple(distinct),
        which=tuple(which),
        cos=tuple(float(c) for c in cos),
        sin=tuple(float(s) for s in sin),
        stiffness=tuple(None if j.is_rigid else float(j.stiffness) for j in manipulator.joints),
        tip_mass=tuple(float(link.tip_mass) for link in manipulator.links),
        tip_inertia=tuple(float(link.tip_inertia) for link in manipulator.links),
        breakpoints=bps,
        labels=labels,
        decoupled=decoupled,
        n_pins=manipulator.n_pins,
        table=member_table(distinct, None),
        distinct_labels=labels[:, [which.index(d) for d in range(len(distinct))]],
    )


def link_end_states(plan: Plan, omega: np.ndarray, interval: np.ndarray | None) -> list[np.ndarray]:
    """States at both ends of every link's basis functions.

    Parameters
    ----------
    plan : Plan
    omega : ndarray, shape (m,)
        rad/s.
    interval : ndarray of int, shape (m,), or None
        Regime interval of each frequency whose bending basis is to be used (so that a
        breakpoint can be evaluated in the basis of either side); None lets the kernel
        :func:`analytic.member.basis.basis_states` choose.

    Returns
    -------
    list of n arrays, shape (m, 2, 6, 6)
        ``[i][k, e, s, b]``: state s at end e (0: x = 0, 1: x = L) of basis b of link i.
    """
    omega = np.asarray(omega, dtype=float)
    forced = None if interval is None else plan.distinct_labels[np.asarray(interval)]
    states = basis_states(plan.table, omega, basis=forced).states  # (m, distinct, 2, 6, 6)
    return [states[:, w] for w in plan.which]


def characteristic_from_states(
    plan: Plan, omega: np.ndarray, states: list[np.ndarray]
) -> np.ndarray:
    """The characteristic matrix from the link end states (see the module docstring).

    Formulation: docs/FORMULATION.md (P.1, P.2, C.1, C.2, C.3, C.4, C.5, C.6, C.7).

    Parameters
    ----------
    plan : Plan
    omega : ndarray, shape (m,)
    states : list of n arrays, shape (m, 2, 6, 6), from :func:`link_end_states`

    Returns
    -------
    ndarray, shape (m, 6 n, 6 n)
    """
    n, m = plan.n, omega.size
    w2 = (np.asarray(omega, dtype=float) ** 2)[:, None]
    out = np.zeros((m, 6 * n, 6 * n))
    mems = plan.members

    def force(i: int) -> float:
        return mems[i].force_scale

    # base O_1 --------------------------------------------------------------------------------
    s0 = states[0][:, 0]
    L1, F1 = mems[0].L, force(0)
    out[:, 0, 0:6] = s0[:, _U] / L1
    out[:, 1, 0:6] = s0[:, _V] / L1
    k1 = plan.stiffness[0]
    if k1 is None:
        out[:, 2, 0:6] = s0[:, _PSI]
    else:
        out[:, 2, 0:6] = (s0[:, _M] - k1 * s0[:, _PSI]) / (F1 * L1 + k1)
    # joints O_2 .. O_n -----------------------------------------------------------------------
    for i in range(1, n):
        r = 3 + 6 * (i - 1)
        prev, cur = slice(6 * (i - 1), 6 * i), slice(6 * i, 6 * (i + 1))
        sl, s0 = states[i - 1][:, 1], states[i][:, 0]
        c, s = plan.cos[i - 1], plan.sin[i - 1]
        lr = math.sqrt(mems[i - 1].L * mems[i].L)
        fr = math.sqrt(force(i - 1) * force(i))
        mb, jb = plan.tip_mass[i - 1], plan.tip_inertia[i - 1]
        out[:, r + 0, cur] = s0[:, _U] / lr
        out[:, r + 0, prev] = -(c * sl[:, _U] + s * sl[:, _V]) / lr
        out[:, r + 1, cur] = s0[:, _V] / lr
        out[:, r + 1, prev] = -(-s * sl[:, _U] + c * sl[:, _V]) / lr
        out[:, r + 2, prev] = (sl[:, _N] - w2 * mb * sl[:, _U]) / fr
        out[:, r + 2, cur] = -(c * s0[:, _N] - s * s0[:, _T]) / fr
        out[:, r + 3, prev] = (sl[:, _T] - w2 * mb * sl[:, _V]) / fr
        out[:, r + 3, cur] = -(s * s0[:, _N] + c * s0[:, _T]) / fr
        k = plan.stiffness[i]
        if k is None:
            out[:, r + 4, cur] = s0[:, _PSI]
            out[:, r + 4, prev] = -sl[:, _PSI]
        else:
            den = fr * lr + k
            out[:, r + 4, cur] = (s0[:, _M] - k * s0[:, _PSI]) / den
            out[:, r + 4, prev] = k * sl[:, _PSI] / den
        out[:, r + 5, prev] = (sl[:, _M] - w2 * jb * sl[:, _PSI]) / (fr * lr)
        out[:, r + 5, cur] = -s0[:, _M] / (fr * lr)
    # end effector ----------------------------------------------------------------------------
    sl = states[n - 1][:, 1]
    Ln, Fn = mems[n - 1].L, force(n - 1)
    mb, jb = plan.tip_mass[n - 1], plan.tip_inertia[n - 1]
    last = slice(6 * (n - 1), 6 * n)
    out[:, 6 * n - 3, last] = (sl[:, _N] - w2 * mb * sl[:, _U]) / Fn
    out[:, 6 * n - 2, last] = (sl[:, _T] - w2 * mb * sl[:, _V]) / Fn
    out[:, 6 * n - 1, last] = (sl[:, _M] - w2 * jb * sl[:, _PSI]) / (Fn * Ln)
    return out


def rigid_body_coefficients(plan: Plan) -> np.ndarray:
    """The basis coefficients of the mechanism's rigid-body modes, from its kinematics.

    A pin at joint j (stiffness 0; j = 0 the shoulder) lets the links j, j + 1, ... turn
    rigidly about O_j while the links before it stay still: a unit rotation starts link j
    with (U, V, Psi) = (0, 0, 1) at x = 0, a link passes its rigid state on as
    (U, V + L Psi, Psi) at x = L, and a joint turns it into the next link's frame with the
    same cos/sin as the continuity rows of :func:`characteristic_from_states`; the forces
    and moments are 0 throughout. Each link's coefficients solve its basis' states at
    x = 0 (a fundamental system, so that 6 x 6 matrix is regular) for its rigid state.
    These p vectors span the null space of M(0) exactly: p is the mechanism's mobility, so
    no singular value has to be told from a small one (an elastic mode far below the links'
    own frequencies makes M(0) nearly singular in one more direction).

    Returns
    -------
    ndarray, shape (p, 6 n)
        One row per pin, in joint order; columns as in :func:`characteristic_from_states`.
    """
    n = plan.n
    pins = [j for j, k in enumerate(plan.stiffness) if k == 0.0]
    zero = np.zeros(1)
    states = link_end_states(plan, zero, plan.interval_of(zero))
    out = np.zeros((len(pins), n, 6))
    rigid = np.zeros((len(pins), 3))  # (U, V, Psi) at x = 0 of link i, one row per pin
    for i in range(n):
        if i > 0:
            c, s = plan.cos[i - 1], plan.sin[i - 1]
            u, v = rigid[:, 0], rigid[:, 1] + plan.members[i - 1].L * rigid[:, 2]
            rigid = np.stack([c * u + s * v, -s * u + c * v, rigid[:, 2]], axis=1)
        for r, j in enumerate(pins):
            if j == i:
                rigid[r] = (0.0, 0.0, 1.0)
        target = np.zeros((6, len(pins)))
        target[[_U, _V, _PSI]] = rigid.T
        out[:, i] = np.linalg.solve(states[i][0, 0], target).T
    return out.reshape(len(pins), 6 * n)


def term_weights(plan: Plan, omega: np.ndarray) -> np.ndarray:
    """How strongly each end state enters the rows of :func:`characteristic_from_states`.

    ``out[m, i, e, s]`` is the sum of the squared coefficients with which state s at end e
    (0: x = 0, 1: x = L) of link i appears in the rows at omega[m] (a state entering a row
    through a body's inertia counts with omega^2 M / F or omega^2 J / (F L)). The column sizes
    sum(weights * states^2) measure each basis function by the terms it contributes, before
    any cancellation, so they include the inertia of heavy bodies.

    Returns
    -------
    ndarray, shape (m, n, 2, 6)
    """
    n = plan.n
    w2 = np.asarray(omega, dtype=float) ** 2
    out = np.zeros((w2.size, n, 2, 6))
    mems = plan.members
    L1, F1 = mems[0].L, mems[0].force_scale
    out[:, 0, 0, _U] = out[:, 0, 0, _V] = 1.0 / L1**2
    k1 = plan.stiffness[0]
    if k1 is None:
        out[:, 0, 0, _PSI] = 1.0
    else:
        den = F1 * L1 + k1
        out[:, 0, 0, _M] = 1.0 / den**2
        out[:, 0, 0, _PSI] = (k1 / den) ** 2
    for i in range(1, n):
        lr = math.sqrt(mems[i - 1].L * mems[i].L)
        fr = math.sqrt(mems[i - 1].force_scale * mems[i].force_scale)
        mb, jb = plan.tip_mass[i - 1], plan.tip_inertia[i - 1]
        cur, prev = out[:, i, 0], out[:, i - 1, 1]
        cur[:, _U] = cur[:, _V] = 1.0 / lr**2
        cur[:, _N] = cur[:, _T] = 1.0 / fr**2
        prev[:, _U] = prev[:, _V] = 1.0 / lr**2 + (w2 * mb / fr) ** 2
        prev[:, _N] = prev[:, _T] = 1.0 / fr**2
        k = plan.stiffness[i]
        if k is None:
            cur[:, _PSI] = 1.0
            prev[:, _PSI] = 1.0 + (w2 * jb / (fr * lr)) ** 2
            cur[:, _M] = 1.0 / (fr * lr) ** 2
        else:
            den = fr * lr + k
            cur[:, _M] = 1.0 / den**2 + 1.0 / (fr * lr) ** 2
            cur[:, _PSI] = (k / den) ** 2
            prev[:, _PSI] = (k / den) ** 2 + (w2 * jb / (fr * lr)) ** 2
        prev[:, _M] = 1.0 / (fr * lr) ** 2
    Ln, Fn = mems[n - 1].L, mems[n - 1].force_scale
    mb, jb = plan.tip_mass[n - 1], plan.tip_inertia[n - 1]
    last = out[:, n - 1, 1]
    last[:, _N] = last[:, _T] = 1.0 / Fn**2
    last[:, _U] = last[:, _V] = (w2 * mb / Fn) ** 2
    last[:, _M] = 1.0 / (Fn * Ln) ** 2
    last[:, _PSI] = (w2 * jb / (Fn * Ln)) ** 2
    return out


def characteristic_matrix(manipulator: Manipulator, theory: str, omega) -> np.ndarray:
    """The block-bidiagonal characteristic matrix M(omega) of the seed paper.

    Formulation: docs/FORMULATION.md (P.1).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    omega : float or array_like, shape (m,)
        Circular frequencies, rad/s, >= 0.

    Returns
    -------
    ndarray, shape (m, 6 n, 6 n)
        Rows and columns as in the module docstring; dimensionless. Its null vectors are the
        basis coefficients of :func:`analytic.member.basis.member_states` (link i in columns
        6 (i - 1) .. 6 i - 1) of a natural mode. Built on the kernel of
        :func:`analytic.member.basis.member_states`, in the basis it chooses at each frequency.
    """
    plan = make_plan(manipulator, theory)
    omega = check_omega(omega)
    return characteristic_from_states(plan, omega, link_end_states(plan, omega, None))
