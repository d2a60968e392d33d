"""The exact dynamic-stiffness solver, with Wittrick-Williams counting so that no mode is missed.

Each link is an exact member: its 6x6 dynamic stiffness K_i(omega) relates the end forces
f = (-N(0), -T(0), -M(0), N(L), T(L), M(L)) to the end displacements d = (U, V, Psi at 0;
U, V, Psi at L) in the link frame. With the end states of the bounded basis of
:mod:`analytic.fields`, d = D c and f = F c, so K = F D^{-1} (solved on reference-scaled rows,
never inverted); the axial and bending blocks decouple. The members are rotated by the
posture's angles and assembled with the lumped joint bodies (-omega^2 M, -omega^2 J), the
joint springs and the shoulder condition of docs/FORMULATION.md on deformation coordinates
(link extensions, deflections and bending rotations, joint rotations), on which every
stiffness acts on coordinates of its own and no stiffness contrast costs precision
(:mod:`analytic._ds_assembly`); an inextensible link's axial rigidity is an exact constraint
on them, never a penalty.

Natural frequencies (:mod:`analytic._ds_solve`): Rayleigh-Ritz upper bounds of exact
static shapes (:mod:`analytic._ds_ritz`) place one batch of Wittrick-Williams counts
J(omega) (:mod:`analytic.wittrick_williams`) just below each wanted frequency; the count,
not the estimate, decides what is bracketed: whatever that batch leaves unresolved is split
by bisection on J until each bracket holds one count and no member pole, or is narrower than
:data:`REPEAT_RTOL` and then holds a repeated root reported with its multiplicity, or a root
on a clamped-clamped member frequency. Each simple root is refined, all together, from the
cubic through the counted points around it, by secant steps on close pairs of points (a
Newton iteration with a difference slope, quadratic) on f = det B / prod det D_p, B the
assembled matrix with member blocks in bordered form, which changes sign only at that root
inside its bracket.

Mode shapes: the nodal displacements are the null space of K(omega_j) (all vectors of a
repeated root); each member's basis coefficients follow from c = D^{-1} d on its deformation
coordinates (the elastic parts b, r, e straight from the DOFs). Where a member is
near or on a pole of its K at omega_j (a clamped-clamped frequency: D singular, K infinite),
that member's block keeps its coefficients as unknowns beside the nodal DOFs (compatibility
D c = d and its end forces F c in the nodal equilibrium), which takes its internal mode from
the null space of D.
"""

from __future__ import annotations

import math

import numpy as np

from analytic import DEFAULT_RTOL  # the one default of both exact methods
from analytic._ds_assembly import DofMap, apply_hat, assemble_hat, dof_map, dof_map_of
from analytic._ds_chain import chain_modes, factor
from analytic._ds_members import (
    AXIAL,
    BENDING,
    end_matrices,
    end_states,
    evaluate_members,
    local_stiffness,
)
from analytic._ds_solve import REPEAT_RTOL, find_roots, make_plan, make_postures
from analytic.fields import T, member_states, member_table
from analytic.shapes import ExactModes
from analytic.wittrick_williams import _check_omega, block
from flexmodes.blas import one_blas_thread
from flexmodes.errors import SolverError
from flexmodes.model import Link, Manipulator, check_theory

#: Loosest ``rtol`` accepted: the brackets must hold a single root well before that.
MAX_RTOL = 1e-2

#: Chains with at most this many DOFs are refined, and their mode vectors found, on the
#: assembled matrix (pivoted LDL^T, SVD; O(N^3) but small); longer ones on the link-by-link
#: factorisation (O(n)), which counts and brackets every chain.
DENSE_DOFS = 60

#: A back-substituted mode vector whose residual exceeds this is taken from the assembled
#: matrix instead (two pivots of the chain nearly singular at once: a part of the chain near
#: its own resonance); those that pass show 1e-17 to 1e-14.
BACKSUB_RTOL = 1e-13

#: Power-iteration steps for the norm of K in the residual of a back-substituted mode (a
#: lower bound within a factor of about 2 after a few steps).
POWER_STEPS = 6

# --------------------------------------------------------------------------------------------
# Members
# --------------------------------------------------------------------------------------------


def member_stiffness(link: Link, theory: str, omega) -> np.ndarray:
    """Exact dynamic stiffness of one link in its local frame.

    Parameters
    ----------
    link : Link
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    omega : float or array_like, shape (m,)
        Circular frequencies, rad/s, >= 0.

    Returns
    -------
    ndarray, shape (m, 6, 6)
        f = K d with d = (U0, V0, Psi0, UL, VL, PsiL) (m, m, rad) and the end forces on the
        member f = (-N(0), -T(0), -M(0), N(L), T(L), M(L)) (N, N, N m). For the inextensible
        theory the axial block is the rigid translation's inertia -omega^2 rho S L / 2 * I,
        exact only with the constraint U0 = UL (see
        :func:`analytic._ds_members.axial_stiffness`).
    """
    omega = _check_omega(omega)
    return local_stiffness(member_table([link], theory), omega)[:, 0]


def member_stiffness_from_basis(link: Link, theory: str, omega) -> np.ndarray:
    """:func:`member_stiffness` computed from :func:`analytic.fields.member_states` itself.

    The reference for the lean evaluation: K = F D^{-1} with the basis states at x = 0 and L
    (axial and bending blocks solved separately; the inextensible axial block as in
    :func:`member_stiffness`). Shape (m, 6, 6).
    """
    omega = _check_omega(omega)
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


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


def dofs(manipulator: Manipulator, theory: str) -> DofMap:
    """The global degrees of freedom and assembly operators (:class:`DofMap`)."""
    return dof_map(manipulator, theory)


def assemble(manipulator: Manipulator, theory: str, omega) -> np.ndarray:
    """Assembled dynamic stiffness K(omega) of the whole manipulator, in physical units.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    omega : float or array_like, shape (m,)
        Circular frequencies, rad/s, >= 0.

    Returns
    -------
    ndarray, shape (m, N, N)
        On the DOFs ``dofs(manipulator, theory).labels``: the chain coordinates of
        :mod:`analytic._ds_assembly` (link extensions e_i and transverse offsets a_i in m,
        rotations in rad; the translation of every joint follows from them through the
        links' relative angles); conjugate forces in N and N m. Its natural frequencies are
        those of the manipulator; it is singular at omega = 0 once per pin.
    """
    omega = _check_omega(omega)
    dm = dof_map(manipulator, theory)
    s = 1.0 / dm.scale
    return assemble_hat(dm, omega) * s[None, :, None] * s[None, None, :]


# --------------------------------------------------------------------------------------------
# Mode shapes
# --------------------------------------------------------------------------------------------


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

    Unknowns: the scaled nodal DOFs q and the coefficients c_p of each flagged block;
    equations: the nodal equilibrium K_reg q + sum_p G_p^T F_p c_p = 0 (K_reg without the
    flagged blocks) and compatibility D_p c_p = G_p q. Bounded at the pole, where D_p is
    singular and the block's internal (clamped-clamped) mode comes out of its null space.
    Scaled as in :func:`analytic.wittrick_williams.bordered` (a fixed, physical scaling:
    equilibrating it numerically would scale the null direction away).

    Returns
    -------
    q_hat : ndarray, shape (N, multiplicity)
    extra : dict mapping (member, kind) to coefficients, shape (size, multiplicity)
    residual : ndarray, shape (multiplicity,)
    """
    local = local.copy()
    for i, kind in flagged:
        rows, _ = block(kind)
        local[0, i, rows[:, None], rows[None, :]] = 0.0
    k_reg = assemble_hat(dm, np.array([omega]), local=local)[0]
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
    v = np.random.default_rng(0).standard_normal(q_hat.shape)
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


def _shapes(
    dm: DofMap,
    theory: str,
    roots: np.ndarray,
    mult: np.ndarray,
    flags: list[list[tuple[int, int]]],
) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """Basis coefficients of every mode at distinct roots with multiplicities.

    Simple roots with no member block near a pole take their vectors from the link-by-link
    factorisation by back substitution (:func:`analytic._ds_chain.chain_modes`, O(n));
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
    states = end_states(table, roots)  # the basis of analytic.fields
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
            if not flagged[j] and mult[j] == 1 and roots[j] > 0 and dm.n_dofs > DENSE_DOFS
        ],
        dtype=int,
    )
    if simple.size:
        sub = members.take(simple)
        *_, stages, _ = factor(ch, roots[simple], sub, sub.near, keep=True)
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
        simple = simple[good]
    rest = np.setdiff1d(np.arange(roots.size), simple)
    if rest.size:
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
    # member coefficients c = D^{-1} d, batched over modes and members, on the deformation
    # coordinates (V0, Psi0, b, r) and (U0, e): the elastic parts b, r and e come straight
    # from the DOFs, and D's rows for them without cancellation (MemberEval), so that a
    # member moving nearly rigidly keeps the relative precision of its deformation
    at = members.take(owner)
    coef = np.zeros((total, n, 6))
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
    if table.axially_rigid:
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
    return coef, residual, [bool(flagged[j]) for j in owner]


# --------------------------------------------------------------------------------------------
# The solver
# --------------------------------------------------------------------------------------------


def natural_modes(
    manipulator: Manipulator, *, theory: str, modes: int, rtol: float = DEFAULT_RTOL
) -> ExactModes:
    """The ``modes`` lowest natural frequencies and member coefficients (dynamic stiffness).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        How many of the lowest natural frequencies, >= 1 (repeated roots repeated;
        rigid-body modes, one per pinned joint, first, as exactly 0.0).
    rtol : float
        Relative tolerance of the root refinement, in (0, 1e-2]: a root is accepted once its
        bracket or its last Newton step is below ``rtol`` relative (the error is then about
        the square of that step); below about 1e-15 the refinement stops at the rounding
        level of the determinant instead.

    Returns
    -------
    ExactModes
        ``omega`` (modes,) rad/s ascending; ``coefficients`` (modes, n, 6) in the basis of
        :func:`analytic.fields.member_states`; ``details``: ``multiplicity``, ``residual``
        (||K q|| / (||K|| ||q||) per mode), ``accuracy`` (estimated relative accuracy of each
        frequency: the last refinement step, or the width of a repeated root's bracket),
        ``coincident`` (modes on a clamped-clamped member frequency), ``rigid_body_modes``,
        ``count_evaluations`` and ``count_batches`` (trial frequencies and batched
        evaluations of the count or determinant) and ``estimated`` (whether the Ritz bounds
        placed the first counts).

    Raises
    ------
    ValueError
        For an unknown theory, ``modes`` < 1 or ``rtol`` outside (0, 1e-2].
    flexmodes.errors.SolverError
        When a root cannot be bracketed or refined.
    """
    check_theory(theory)
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1; got {modes!r}")
    check_rtol(rtol)
    # thousands of tiny factorisations: a multithreaded BLAS only slows them down
    with one_blas_thread():
        return _natural_modes(manipulator, theory, modes, float(rtol))


def check_rtol(rtol: float) -> float:
    """Return ``rtol`` if it is a relative tolerance in (0, 1e-2], else raise ValueError."""
    if (
        isinstance(rtol, bool)
        or not isinstance(rtol, int | float)
        or not math.isfinite(rtol)
        or not 0.0 < rtol <= MAX_RTOL
    ):
        raise ValueError(f"rtol must be a number in (0, {MAX_RTOL:g}]; got {rtol!r}")
    return float(rtol)


def _natural_modes(manipulator: Manipulator, theory: str, modes: int, rtol: float) -> ExactModes:
    plan = make_plan(manipulator, theory)
    angles = np.array([[j.angle_deg for j in manipulator.joints[1:]]])
    ps = make_postures(plan, angles)
    dm = dof_map_of(plan, ps, 0)
    found = find_roots(plan, ps, modes, rtol, dense=dm.n_dofs <= DENSE_DOFS)
    zero = plan.zero
    roots = ([0.0] if zero else []) + found.omega.tolist()
    mult = ([zero] if zero else []) + found.multiplicity.tolist()
    widths = ([0.0] if zero else []) + found.accuracy.tolist()
    flags = ([[]] if zero else []) + found.flags
    # only the roots up to the wanted count get mode shapes
    counts = np.cumsum(mult)
    keep = int(np.searchsorted(counts, modes)) + 1
    roots_arr = np.array(roots[:keep])
    mult_arr = np.array(mult[:keep], dtype=int)
    coef, residual, augmented = _shapes(dm, theory, roots_arr, mult_arr, flags[:keep])
    owner = np.repeat(np.arange(keep), mult_arr)[:modes]
    details = {
        "multiplicity": [int(mult_arr[j]) for j in owner],
        "residual": [float(v) for v in residual[:modes]],
        "accuracy": [float(widths[j]) for j in owner],
        "coincident": [bool(flags[j]) for j in owner],
        "bordered": augmented[:modes],
        "rigid_body_modes": zero,
        "count_evaluations": found.frequencies,
        "count_batches": found.batches,
        "estimated": found.estimated,
    }
    return ExactModes(omega=roots_arr[owner], coefficients=coef[:modes], details=details)


#: Postures searched together by :func:`sweep_frequencies`: enough to amortise the Python
#: work of a search over many postures, few enough that a batch's arrays stay in cache.
SWEEP_BATCH = 64


def sweep_frequencies(
    manipulator: Manipulator,
    angles_deg: np.ndarray,
    *,
    theory: str,
    modes: int,
    rtol: float = DEFAULT_RTOL,
    batch: int = SWEEP_BATCH,
) -> np.ndarray:
    """The ``modes`` lowest natural frequencies of ``manipulator`` in many postures at once.

    The count, bisection and refinement of :func:`natural_modes` run on ``batch`` postures
    together (every array of the search carries a posture index), so the Python work of one
    search is shared by the batch; no mode shapes.

    Parameters
    ----------
    manipulator : Manipulator
        Its link, joint and body data; its own angles are ignored.
    angles_deg : ndarray, shape (P, n - 1)
        theta_2 ... theta_n of each posture, degrees.
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        How many of the lowest natural frequencies, >= 1 (repeated roots repeated,
        rigid-body modes first as 0.0).
    rtol : float
        As in :func:`natural_modes`.
    batch : int
        Postures per search, >= 1.

    Returns
    -------
    ndarray, shape (P, modes)
        rad/s, ascending in each row.

    Raises
    ------
    flexmodes.errors.SolverError
        When a root of some posture cannot be bracketed or refined (the batch is then
        searched posture by posture, so that the error is that posture's).
    """
    check_theory(theory)
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1; got {modes!r}")
    check_rtol(rtol)
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch must be an integer >= 1; got {batch!r}")
    angles = np.asarray(angles_deg, dtype=float)
    plan = make_plan(manipulator, theory)
    out = np.zeros((angles.shape[0], modes))
    with one_blas_thread():
        for start in range(0, angles.shape[0], batch):
            chunk = angles[start : start + batch]
            out[start : start + chunk.shape[0]] = _batch_frequencies(
                plan, chunk, modes, float(rtol)
            )
    return out


def _batch_frequencies(plan, angles: np.ndarray, modes: int, rtol: float) -> np.ndarray:
    ps = make_postures(plan, angles)
    dense = dof_map_of(plan, ps, 0).n_dofs <= DENSE_DOFS
    try:
        found = find_roots(plan, ps, modes, rtol, dense=dense, probe=False)
    except SolverError:
        if angles.shape[0] == 1:
            raise
        # one posture's trouble: find it, and let its own search raise
        return np.concatenate([_batch_frequencies(plan, row[None], modes, rtol) for row in angles])
    out = np.zeros((angles.shape[0], modes))
    # rigid-body modes (0.0) first, then each root repeated by its multiplicity
    owner = np.repeat(found.post, found.multiplicity)
    omega = np.repeat(found.omega, found.multiplicity)
    rank = np.arange(owner.size) - np.searchsorted(owner, owner) + plan.zero
    keep = rank < modes
    out[owner[keep], rank[keep]] = omega[keep]
    return out


__all__ = [
    "DEFAULT_RTOL",
    "REPEAT_RTOL",
    "SWEEP_BATCH",
    "assemble",
    "check_rtol",
    "dofs",
    "member_stiffness",
    "member_stiffness_from_basis",
    "natural_modes",
    "sweep_frequencies",
]
