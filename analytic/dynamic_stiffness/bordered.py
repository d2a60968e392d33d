"""The Wittrick-Williams count of a whole structure from its assembled (bordered) matrix.

The reference implementation of J(omega) = J0 + s{K} (formulas in
:mod:`analytic.dynamic_stiffness.counting`): :func:`bordered` builds the assembled dynamic
stiffness with the member blocks near a pole kept in bordered form, :func:`evaluate_dense`
reads its inertia and determinant off a Bunch-Kaufman LDL^T (O(n^3) a frequency), and
:func:`evaluate` / :func:`count` give the same from the link-by-link factorisation of
:mod:`analytic.dynamic_stiffness.chain` (O(n)), which the solver uses. The tests check one
against the other and both against brute-force counts.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from analytic.dynamic_stiffness.chain import Chain, factor
from analytic.dynamic_stiffness.counting import Count, make_count
from analytic.dynamic_stiffness.dofs import DofMap, assemble_hat, dof_map
from analytic.dynamic_stiffness.stiffness import (
    NEAR_POLE,
    MemberEval,
    border,
    evaluate_members,
    members_for_count,
    without_blocks,
)
from analytic.linalg import ldl_inertia
from analytic.member.constants import MemberTable, member_table
from analytic.request import check_omega
from flexmodes.model import Link, Manipulator


def negative_count(matrices: np.ndarray) -> np.ndarray:
    """Number of negative eigenvalues of each symmetric matrix, from LDL^T factorisations.

    Formulation: docs/FORMULATION.md (W.5).

    Parameters
    ----------
    matrices : ndarray, shape (m, N, N)
        Symmetric (only the lower triangle is read).

    Returns
    -------
    ndarray of int, shape (m,)
        By Sylvester's law, the negative pivots of a Bunch-Kaufman LDL^T (LAPACK ``dsytrf``).
    """
    return ldl_inertia(matrices)[0]


def member_j0(link: Link, theory: str, omega) -> np.ndarray:
    """Natural frequencies of ``link`` clamped at both ends below each ``omega``.

    Formulation: docs/FORMULATION.md (W.2, W.3, W.4).

    Parameters
    ----------
    link : Link
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    omega : float or array_like, shape (m,)
        Circular frequencies, rad/s, >= 0.

    Returns
    -------
    ndarray of int, shape (m,)
        Axial plus bending clamped-clamped counts.
    """
    table = member_table([link], theory)
    return evaluate_members(table, check_omega(omega)).counts.sum(axis=(1, 2))


class Bordered(NamedTuple):
    """The bordered matrix of :func:`bordered` and what its inertia and determinant need."""

    #: B, shape (m, N + 2 sum k_p, N + 2 sum k_p).
    matrix: np.ndarray
    #: sum k_p, so that s{K} = s{B} - shift.
    shift: int
    #: Sign of the product of det D_p (rows scaled as in B) over the active blocks, (m,).
    d_sign: np.ndarray
    #: log |.| of that product, (m,).
    d_log: np.ndarray


def bordered(
    dofs: DofMap,
    omega: np.ndarray,
    members: MemberEval,
    blocks: list[tuple[int, int]],
    active: np.ndarray | None = None,
) -> Bordered:
    """The assembled dynamic stiffness with member ``blocks`` kept in bordered form.

    Formulation: docs/FORMULATION.md (D.8, W.6).

    For a block p of member i (end displacements d_p = G_p q, d_p = D_p c_p, end forces
    f_p = F_p c_p), instead of adding G_p^T F_p D_p^{-1} G_p to K, the unknowns c_p and a
    multiplier l_p are kept beside the scaled nodal DOFs q:

        B = [[K_reg,   0,     -G_p^T],
             [0,       H_p,    D_p^T],
             [-G_p,    D_p,    0    ]],   H_p = D_p^T F_p (symmetric),

    whose Schur complement on q is K (eliminate c_p = D_p^{-1} G_p q and l_p). By Haynsworth's
    inertia additivity s{B} = s{K} + k_p (the middle 2 k_p x 2 k_p block has inertia (k_p, k_p)
    when D_p is regular), and B stays bounded through the pole of K_p, so its inertia and
    determinant are accurate there. Each bordered block is scaled by a fixed congruence
    (c_p by sqrt(L / E I), l_p by its inverse over the reference sizes) to O(1) entries.

    Parameters
    ----------
    dofs : DofMap
    omega : ndarray, shape (m,)
    members : MemberEval
        The members at omega (:func:`analytic.dynamic_stiffness.stiffness.evaluate_members`).
    blocks : list of (member, kind)
        kind 0 axial, 1 bending.
    active : ndarray of bool, shape (m, len(blocks)), optional
        Where False, the block stays in K and its rows of B are the decoupled filler
        [[I, 0], [0, -I]] (inertia (k, k), |det| 1), so that one matrix size serves a whole
        batch; default all True.

    Returns
    -------
    matrix : ndarray, shape (m, N + 2 sum k_p, N + 2 sum k_p)
        B.
    shift : int
        sum k_p, so that s{K} = s{B} - shift.
    d_sign, d_log : ndarray, shape (m,)
        Sign and log |.| of the product of det D_p (rows scaled as in B) over the active
        blocks: det B / prod det D_p is free of the zeros det B has at the blocks' poles.
    """
    if not blocks:
        k_hat = assemble_hat(dofs, omega, local=members.local_rel)
        return Bordered(k_hat, 0, np.ones(omega.size), np.zeros(omega.size))
    m = omega.size
    if active is None:
        active = np.ones((m, len(blocks)), dtype=bool)
    mask = np.zeros(members.near.shape, dtype=bool)
    for col, (i, kind) in enumerate(blocks):
        mask[:, i, kind] |= active[:, col]
    k_reg = assemble_hat(dofs, omega, local=without_blocks(members.local_rel, mask))
    ndof = dofs.n_dofs
    sizes = [2 if kind == 0 else 4 for _, kind in blocks]
    total = ndof + 2 * sum(sizes)
    out = np.zeros((m, total, total))
    out[:, :ndof, :ndof] = k_reg
    offset = ndof
    d_sign = np.ones(m)
    d_log = np.zeros(m)
    for col, ((i, kind), k) in enumerate(zip(blocks, sizes, strict=True)):
        bd = border(members, np.array([i]), kind)
        on = active[:, col, None]  # (m, 1)
        d_sign *= np.where(on[:, 0], bd.d_sign[:, 0], 1.0)
        d_log += np.where(on[:, 0], bd.d_log[:, 0], 0.0)
        gp = bd.coupling(dofs.gather_rel[[i]])[0]  # (k, N)
        lam = slice(offset + k, offset + 2 * k)
        out[:, offset : offset + 2 * k, offset : offset + 2 * k] = bd.matrix(on)[:, 0]
        out[:, lam, :ndof] = -gp[None] * on[:, :, None]
        out[:, :ndof, lam] = -gp.T[None] * on[:, :, None]
        offset += 2 * k
    return Bordered(out, sum(sizes), d_sign, d_log)


def evaluate(dofs: DofMap, omega, *, mask: np.ndarray | None = None) -> Count:
    """The Wittrick-Williams count and det K at a batch of trial frequencies.

    Parameters
    ----------
    dofs : DofMap
    omega : ndarray, shape (m,)
        rad/s.
    mask : ndarray of bool, shape (m, n, 2), optional
        Member blocks to keep in bordered form (:func:`bordered`) at each frequency; by
        default those near a pole of their stiffness (``near`` of
        :class:`~analytic.dynamic_stiffness.stiffness.MemberEval`). Any choice gives the same count.

    Returns
    -------
    Count
        ``j`` (m,) = ``j0`` + ``s``; ``j0`` (m,); ``s`` (m,) negative eigenvalues of K;
        ``members`` (m, n, 2) clamped-clamped counts (axial, bending) of each member;
        ``sign`` (m,) and ``logabs`` (m,): f = det B / prod det D_p = sign exp(logabs), B the
        (bordered) matrix, D_p the bordered blocks' end matrices (so that f changes sign at
        roots only, not at the bordered blocks' poles), up to a positive constant;
        ``sign_k`` (m,) the sign (-1)^s of det K; ``mask`` (m, n, 2) as used; ``near``
        (m, n, 2) the blocks near a pole at omega.

    Notes
    -----
    The inertia and determinant come from the link-by-link block LDL^T of
    :mod:`analytic.dynamic_stiffness.chain` (O(n) a frequency); :func:`bordered` and
    :func:`negative_count` give the same from the assembled matrix.
    """
    return evaluate_chain(dofs.table, dofs.chain, omega, mask=mask)


def evaluate_chain(
    table: MemberTable, ch: Chain, omega, *, mask: np.ndarray | None = None
) -> Count:
    """:func:`evaluate` on a member table and a :class:`analytic.dynamic_stiffness.chain.Chain`
    (which may hold several postures, ``omega`` then posture-major)."""
    omega, mem, use = members_for_count(table, omega, mask)
    s, sign, logabs, _, _ = factor(ch, omega, mem, use)
    return make_count(mem.counts, mem.near, use, s, sign, logabs)


def evaluate_dense(dofs: DofMap, omega, *, mask: np.ndarray | None = None) -> Count:
    """:func:`evaluate` (same parameters and returns) from the assembled (bordered) matrix and
    its Bunch-Kaufman LDL^T (O(n^3) a frequency), whose pivoting keeps every member's rounding
    at its own scale: the solver's final refinement steps use it on chains of up to
    :data:`analytic.dynamic_stiffness.DENSE_DOFS` DOFs.
    """
    omega, mem, use = members_for_count(dofs.table, omega, mask)
    m = omega.size
    flat = use.reshape(m, -1)
    s = np.empty(m, dtype=int)
    sign = np.empty(m)
    logabs = np.empty(m)
    if not flat.any():
        groups = [np.arange(m)]
        patterns = [flat[0]]
    else:
        # one bordered matrix size per pattern of near blocks (most frequencies have none)
        if flat.shape[1] <= 62:
            keys = flat @ (np.int64(1) << np.arange(flat.shape[1], dtype=np.int64))
            _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        else:  # pragma: no cover - more than 31 links
            _, first, inverse = np.unique(flat, axis=0, return_index=True, return_inverse=True)
        inverse = np.asarray(inverse).ravel()
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(first.size + 1))
        groups = [order[bounds[g] : bounds[g + 1]] for g in range(first.size)]
        patterns = [flat[i] for i in first]
    for idx, pattern in zip(groups, patterns, strict=True):
        blocks = [(int(i), int(kind)) for i, kind in np.argwhere(pattern.reshape(-1, 2))]
        sub = mem if idx.size == m else mem.take(idx)
        mats, shift, d_sign, d_log = bordered(dofs, omega[idx], sub, blocks)
        neg, la = ldl_inertia(mats)
        s[idx] = neg - shift
        # det B / prod det D_p: the bordered blocks' det D_p vanish at their poles, det B
        # with them; divided out, the function changes sign at the roots only
        sign[idx] = np.where(neg % 2 == 0, 1.0, -1.0) * d_sign
        logabs[idx] = la - d_log
    return make_count(mem.counts, mem.near, use, s, sign, logabs)


def j0(manipulator: Manipulator, theory: str, omega) -> np.ndarray:
    """J0(omega): clamped-clamped member frequencies below omega, summed over the links.

    Returns
    -------
    ndarray of int, shape (m,)
    """
    table = member_table(manipulator.links, theory)
    return evaluate_members(table, check_omega(omega)).counts.sum(axis=(1, 2))


def count(manipulator: Manipulator, theory: str, omega) -> np.ndarray:
    """J(omega): the number of natural frequencies of ``manipulator`` strictly below omega.

    Formulation: docs/FORMULATION.md (W.1).

    Rigid-body (0 Hz) modes count as below any omega > 0.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    omega : float or array_like, shape (m,)
        Circular frequencies, rad/s, > 0.

    Returns
    -------
    ndarray of int, shape (m,)
    """
    omega = check_omega(omega)
    return evaluate(dof_map(manipulator, theory), omega).j


__all__ = [
    "NEAR_POLE",
    "bordered",
    "count",
    "evaluate",
    "evaluate_dense",
    "j0",
    "member_j0",
    "negative_count",
]
