"""Mode shapes of the dynamic-stiffness solver: the basis coefficients of every member at
each natural frequency.

The nodal displacements are the null space of K(omega_j) (all vectors of a repeated root),
from the link-by-link factorisation by back substitution on long chains
(:func:`analytic.dynamic_stiffness.chain.chain_modes`) or from the assembled matrix (its
SVD); each member's coefficients follow from c = D^{-1} d on its deformation coordinates.
A member near or on a pole of its K (a clamped-clamped frequency, D singular) keeps its
coefficients as unknowns beside the nodal DOFs in an augmented matrix, whose null space
holds that member's internal mode.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.random import default_rng  # imported with the solver, not in its clock

from analytic.dynamic_stiffness.chain import chain_modes, factor
from analytic.dynamic_stiffness.dofs import DofMap, apply_hat, assemble_hat
from analytic.dynamic_stiffness.stiffness import (
    AXIAL,
    BENDING,
    block,
    end_matrices,
    evaluate_members,
    without_blocks,
)
from analytic.member.basis import end_states
from analytic.member.constants import T


def _null_vectors(mats: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` right singular vectors of smallest singular value of each matrix,
    shape (m, size, count), and their relative residuals sigma / sigma_max, (m, count)."""
    _, sv, vt = np.linalg.svd(mats)
    vecs = np.swapaxes(vt[:, -count:][:, ::-1], -1, -2)
    res = sv[:, -count:][:, ::-1] / np.maximum(sv[:, :1], np.finfo(float).tiny)
    return vecs, res


def _augmented(dm: DofMap, omega: float, states, local, flagged, multiplicity: int):
    """Modes at one root with the member blocks ``flagged`` (near or on their pole) keeping
    their basis coefficients as unknowns.

    Formulation: docs/FORMULATION.md (D.9).

    Unknowns: the scaled nodal DOFs q and the coefficients c_p of each flagged block;
    equations: the nodal equilibrium K_reg q + sum_p G_p^T F_p c_p = 0 (K_reg without the
    flagged blocks) and compatibility D_p c_p = G_p q. Bounded at the pole, where D_p is
    singular and the block's internal (clamped-clamped) mode comes out of its null space.
    Scaled as in :func:`analytic.dynamic_stiffness.bordered.bordered` (a fixed, physical scaling:
    equilibrating it numerically would scale the null direction away).

    Returns
    -------
    q_hat : ndarray, shape (N, multiplicity)
    extra : dict mapping (member, kind) to coefficients, shape (size, multiplicity)
    residual : ndarray, shape (multiplicity,)
    """
    mask = np.zeros((*local.shape[:2], 2), dtype=bool)
    for i, kind in flagged:
        mask[0, i, kind] = True
    k_reg = assemble_hat(dm, np.array([omega]), local=without_blocks(local, mask))[0]
    d_mat, f_mat = end_matrices(states[0])
    ndof = dm.n_dofs
    sizes = [2 if kind == 0 else 4 for _, kind in flagged]
    offsets = ndof + np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    total = ndof + sum(sizes)
    aug = np.zeros((total, total))
    aug[:ndof, :ndof] = k_reg
    table = dm.table
    alphas = []
    for (i, kind), size, row in zip(flagged, sizes, offsets, strict=True):
        rows, cols = block(kind)
        alpha = math.sqrt(table.L[i] / table.EI[i])
        ref = np.where(np.isin(rows, [2, 5]), 1.0, table.L[i])
        gblk = dm.gather_hat[i][rows]  # (size, N)
        aug[:ndof, row : row + size] = gblk.T @ f_mat[i][rows][:, cols] * alpha
        aug[row : row + size, row : row + size] = d_mat[i][rows][:, cols] / ref[:, None]
        aug[row : row + size, :ndof] = -gblk / (ref * alpha)[:, None]
        alphas.append(alpha)
    vecs, res = _null_vectors(aug[None], multiplicity)
    vecs, res = vecs[0], res[0]
    extra = {
        (i, kind): vecs[row : row + size] * alpha
        for (i, kind), size, row, alpha in zip(flagged, sizes, offsets, alphas, strict=True)
    }
    return vecs[:ndof], extra, res


def _residual(dm: DofMap, local: np.ndarray, omega: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """||K_hat q|| / (||K_hat|| ||q||) of mode vectors q (m, N) on the scaled DOFs, without
    assembling K_hat: ||K_hat||_2 is estimated from below by power iteration (so the
    residual errs on the large side)."""
    kq = apply_hat(dm, local, omega, q_hat)
    v = default_rng(0).standard_normal(q_hat.shape)
    norm = np.zeros(omega.size)
    for _ in range(POWER_STEPS):
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
        v = apply_hat(dm, local, omega, v)
        norm = np.maximum(norm, np.linalg.norm(v, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.linalg.norm(kq, axis=1) / (norm * np.linalg.norm(q_hat, axis=1))
    return np.where(np.isfinite(out), out, np.inf)


#: The assembled matrices whose null vectors give mode shapes are formed at most about this
#: many bytes at a time (with their SVD), so that memory stays linear in the number of modes.
SHAPE_CHUNK_BYTES = 64 * 2**20


def _null_space_vectors(dm, roots, local, group, c, start, d_loc, d_rel, residual) -> None:
    """The ``c`` null vectors of the assembled matrix at the roots ``group`` (indices), into
    the end displacements ``d_loc``, deformation coordinates ``d_rel`` and ``residual`` of
    their modes (rows ``start[j]`` on)."""
    k_hat = assemble_hat(dm, roots[group], local=local[group])
    vecs, res = _null_vectors(k_hat, c)
    for g, j in enumerate(group):
        d_loc[start[j] : start[j] + c] = np.einsum("kan,nc->cka", dm.gather_hat, vecs[g])
        d_rel[start[j] : start[j] + c] = np.einsum("kan,nc->cka", dm.gather_rel, vecs[g])
        residual[start[j] : start[j] + c] = res[g]


def mode_shapes(
    dm: DofMap,
    theory: str,
    roots: np.ndarray,
    mult: np.ndarray,
    flags: list[list[tuple[int, int]]],
    *,
    dense: bool,
) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """Basis coefficients of every mode at distinct roots with multiplicities.

    ``dense``: the chain is short enough (``n_dofs <= DENSE_DOFS`` of
    :mod:`analytic.dynamic_stiffness`) that every vector comes from the assembled matrix.

    Simple roots with no member block near a pole take their vectors from the link-by-link
    factorisation by back substitution (:func:`analytic.dynamic_stiffness.chain.chain_modes`, O(n));
    repeated roots and roots on or near a member pole from the assembled matrix (its null
    space, or the augmented matrix of :func:`_augmented`).

    Returns
    -------
    coefficients : ndarray, shape (sum mult, n, 6)
    residual : ndarray, shape (sum mult,)
        How singular the matrix the vector was taken from is at the root: the singular
        pivot's smallest |eigenvalue| relative to its largest (back substitution), or
        ||A v|| / (||A|| ||v||) (assembled or augmented matrix A).
    bordered : list of bool
        Whether a mode came from the augmented matrix.
    """
    table, ch = dm.table, dm.chain
    n = table.n
    states = end_states(table, roots)  # the basis of analytic.member.basis
    members = evaluate_members(table, roots)
    local, near = members.local_rel, members.near
    owner = np.repeat(np.arange(roots.size), mult)
    total = owner.size
    d_loc = np.zeros((total, n, 6))
    d_rel = np.zeros((total, n, 6))  # deformation coordinates (U0, V0, Psi0, e, b, r)
    residual = np.zeros(total)
    extra: dict[tuple[int, int, int], np.ndarray] = {}  # (mode, member, kind) -> c
    start = np.concatenate([[0], np.cumsum(mult)[:-1]]).astype(int)
    flagged = [
        sorted(set(fl) | {(int(i), int(k)) for i, k in np.argwhere(near[j])})
        for j, fl in enumerate(flags)
    ]
    # back substitution on long chains; the assembled matrix's null space (SVD) on short ones
    simple = np.array(
        [
            j
            for j in range(roots.size)
            if not flagged[j] and mult[j] == 1 and roots[j] > 0 and not dense
        ],
        dtype=int,
    )
    if simple.size:
        simple = _back_substituted(dm, members, roots, simple, start, d_loc, d_rel, residual)
    rest = np.setdiff1d(np.arange(roots.size), simple)
    if rest.size:
        _assembled_vectors(
            dm, roots, mult, rest, flagged, states, local, start, d_loc, d_rel, residual, extra
        )
    coef = _member_coefficients(table, members, owner, d_rel, extra)
    if table.axially_rigid:
        _inextensible_axial(table, ch, roots, owner, d_loc, states, coef)
    return coef, residual, [bool(flagged[j]) for j in owner]


def _back_substituted(dm, members, roots, simple, start, d_loc, d_rel, residual) -> np.ndarray:
    """The vectors of the simple roots ``simple`` (indices) by back substitution through the
    link-by-link factorisation, into ``d_loc``, ``d_rel`` and ``residual``; returns the roots
    whose vector passed :data:`BACKSUB_RTOL` (the others go to the assembled matrix)."""
    ch, n = dm.chain, dm.table.n
    sub = members.take(simple)
    stages = factor(ch, roots[simple], sub, sub.near, keep=True).stages
    # the most singular pivot starts the vector; the next one is a second opinion where
    # a part of the chain is near its own resonance (the better residual wins)
    best, best_q, best_res = None, None, np.full(simple.size, np.inf)
    for rank in range(min(2, 2 * n)):
        vec, q = chain_modes(ch, stages, rank)
        res = _residual(dm, sub.local_rel, roots[simple], q / dm.scale)
        better = res < best_res
        best = vec if best is None else np.where(better[:, None, None], vec, best)
        best_q = q if best_q is None else np.where(better[:, None], q, best_q)
        best_res = np.minimum(res, best_res)
    good = best_res <= BACKSUB_RTOL
    d_loc[start[simple[good]]] = best[good]
    d_rel[start[simple[good]]] = np.einsum("kan,mn->mka", dm.relative, best_q[good])
    residual[start[simple[good]]] = best_res[good]
    return simple[good]


def _assembled_vectors(
    dm, roots, mult, rest, flagged, states, local, start, d_loc, d_rel, residual, extra
) -> None:
    """The vectors of the roots ``rest`` (indices) from the assembled matrix: its null space
    (SVD) where no member block is flagged, else the augmented matrix of :func:`_augmented`,
    whose bordered blocks' coefficients go to ``extra``; into ``d_loc``, ``d_rel`` and
    ``residual``."""
    step = max(1, SHAPE_CHUNK_BYTES // (24 * dm.n_dofs**2))
    for c in sorted({int(mult[j]) for j in rest if not flagged[j]}):
        every = [int(j) for j in rest if mult[j] == c and not flagged[j]]
        for a in range(0, len(every), step):
            group = every[a : a + step]
            _null_space_vectors(dm, roots, local, group, c, start, d_loc, d_rel, residual)
    for j in rest:
        if not flagged[j]:
            continue
        c = int(mult[j])
        vecs, blocks, res = _augmented(
            dm, float(roots[j]), states[j : j + 1], local[j : j + 1], flagged[j], c
        )
        d_loc[start[j] : start[j] + c] = np.einsum("kan,nc->cka", dm.gather_hat, vecs)
        d_rel[start[j] : start[j] + c] = np.einsum("kan,nc->cka", dm.gather_rel, vecs)
        residual[start[j] : start[j] + c] = res
        for (i, kind), values in blocks.items():
            for k in range(c):
                extra[(start[j] + k, i, kind)] = values[:, k]


def _member_coefficients(table, members, owner, d_rel, extra) -> np.ndarray:
    """Each mode's member coefficients c = D^{-1} d, shape (M, n, 6), from the deformation
    coordinates ``d_rel`` (M, n, 6), the blocks solved in bordered form taken from ``extra``."""
    # member coefficients c = D^{-1} d, batched over modes and members, on the deformation
    # coordinates (V0, Psi0, b, r) and (U0, e): the elastic parts b, r and e come straight
    # from the DOFs, and D's rows for them without cancellation (MemberEval), so that a
    # member moving nearly rigidly keeps the relative precision of its deformation
    at = members.take(owner)
    coef = np.zeros(d_rel.shape)
    # the blocks solved in bordered form keep their coefficients from there; their D may be
    # exactly singular (a root on a clamped-clamped frequency), so it is not solved with
    d_bend = at.d_bending_rel.copy()
    d_ax = at.axial_rel_all()[0].copy() if not table.axially_rigid else None
    for mode, i, kind in extra:
        if kind == 1:
            d_bend[mode, i] = np.eye(4)
        elif d_ax is not None:
            d_ax[mode, i] = np.eye(2)
    with np.errstate(divide="ignore", invalid="ignore"):
        rhs = d_rel[:, :, BENDING]
        coef[:, :, 2:6] = np.linalg.solve(d_bend, rhs[..., None])[..., 0]
        if d_ax is not None:
            rhs = d_rel[:, :, AXIAL]
            coef[:, :, 0:2] = np.linalg.solve(d_ax, rhs[..., None])[..., 0]
    for (mode, i, kind), values in extra.items():
        coef[mode, i, block(kind)[1]] = values
    return coef


def _inextensible_axial(table, ch, roots, owner, d_loc, states, coef) -> None:
    """The axial coefficients of inextensible links, into ``coef``: U = c0 L, and the axial
    force N(0) = c1 F as the reaction of each joint's axial equilibrium, tip inwards."""
    n, total = table.n, owner.size
    # U = c0 L everywhere; the axial force N(0) = c1 F is the reaction found by the
    # axial equilibrium of each joint, from the tip inwards (FORMULATION.md)
    w2 = roots[owner] ** 2
    u = d_loc[:, :, 0]  # (M, n)
    coef[:, :, 0] = u / table.L[None, :]
    t0 = np.einsum("mkb,mkb->mk", states[owner][:, :, 0, T, 2:6], coef[:, :, 2:6])
    n0 = np.zeros((total, n))
    for i in range(n - 1, -1, -1):
        n_end = w2 * ch.tip_mass[i] * u[:, i]
        if i + 1 < n:
            c, sn = float(np.ravel(ch.cos[i])[0]), float(np.ravel(ch.sin[i])[0])
            n_end = n_end + n0[:, i + 1] * c - t0[:, i + 1] * sn
        n0[:, i] = n_end + w2 * table.rhoS[i] * table.L[i] * u[:, i]
    coef[:, :, 1] = n0 / table.force_scale[None, :]


#: A back-substituted mode vector whose residual exceeds this is taken from the assembled
#: matrix instead (two pivots of the chain nearly singular at once: a part of the chain near
#: its own resonance); those that pass show 1e-17 to 1e-14.
BACKSUB_RTOL = 1e-13


#: Power-iteration steps for the norm of K in the residual of a back-substituted mode (a
#: lower bound within a factor of about 2 after a few steps).
POWER_STEPS = 6
