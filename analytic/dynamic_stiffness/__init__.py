"""The exact dynamic-stiffness solver, with Wittrick-Williams counting so that no mode is missed.

Each link is an exact member: its 6x6 dynamic stiffness K_i(omega) relates the end forces
f = (-N(0), -T(0), -M(0), N(L), T(L), M(L)) to the end displacements d = (U, V, Psi at 0;
U, V, Psi at L) in the link frame. With the end states of the bounded basis of
:mod:`analytic.member.basis`, d = D c and f = F c, so K = F D^{-1} (solved on reference-scaled rows,
never inverted); the axial and bending blocks decouple. The members are rotated by the
posture's angles and assembled with the lumped joint bodies (-omega^2 M, -omega^2 J), the
joint springs and the shoulder condition of docs/FORMULATION.md on deformation coordinates
(link extensions, deflections and bending rotations, joint rotations), on which every
stiffness acts on coordinates of its own and no stiffness contrast costs precision
(:mod:`analytic.dynamic_stiffness.dofs`); an inextensible link's axial rigidity is an exact
constraint on them, never a penalty.

Natural frequencies (:mod:`analytic.dynamic_stiffness.roots`): Rayleigh-Ritz upper bounds of exact
static shapes (:mod:`analytic.dynamic_stiffness.estimates`) place one batch of Wittrick-Williams
counts J(omega) (:mod:`analytic.dynamic_stiffness.counting`) just below each wanted frequency; the
count, not the estimate, decides what is bracketed: whatever that batch leaves unresolved is split
by bisection on J until each bracket holds one count and no member pole, or is narrower than
:data:`REPEAT_RTOL` and then holds a repeated root reported with its multiplicity, or a root
on a clamped-clamped member frequency. Each simple root is refined, all together, from the
cubic through the counted points around it, by the root of the quartic through f at five
points around each estimate (a stencil sized to the estimate's error) on f = det B / prod det D_p, B
the assembled matrix with member blocks in bordered form, which changes sign only at that root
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

import numpy as np

from analytic.dynamic_stiffness.dofs import DofMap, assemble_hat, dof_map, dof_map_of
from analytic.dynamic_stiffness.modes import mode_shapes
from analytic.dynamic_stiffness.roots import REPEAT_RTOL, find_roots, make_chain_plan, make_postures
from analytic.dynamic_stiffness.stiffness import local_stiffness
from analytic.member.constants import member_table
from analytic.request import (
    DEFAULT_RTOL,  # the one default of both exact methods
    check_omega,
    check_rtol,
)
from analytic.shapes import ExactModes
from flexmodes.blas import one_blas_thread
from flexmodes.errors import SolverError
from flexmodes.model import Link, Manipulator, check_modes, check_theory

#: Chains with at most this many DOFs are refined, and their mode vectors found, on the
#: assembled matrix (pivoted LDL^T, SVD; O(N^3) but small); longer ones on the link-by-link
#: factorisation (O(n)), which counts and brackets every chain.
DENSE_DOFS = 60


# --------------------------------------------------------------------------------------------
# Members
# --------------------------------------------------------------------------------------------


def member_stiffness(link: Link, theory: str, omega) -> np.ndarray:
    """Exact dynamic stiffness of one link in its local frame.

    Formulation: docs/FORMULATION.md (D.2, D.3).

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
        :func:`analytic.dynamic_stiffness.stiffness.axial_stiffness`).
    """
    omega = check_omega(omega)
    return local_stiffness(member_table([link], theory), omega)[:, 0]


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


def dofs(manipulator: Manipulator, theory: str) -> DofMap:
    """The global degrees of freedom and assembly operators (:class:`DofMap`)."""
    return dof_map(manipulator, theory)


def assemble(manipulator: Manipulator, theory: str, omega) -> np.ndarray:
    """Assembled dynamic stiffness K(omega) of the whole manipulator, in physical units.

    Formulation: docs/FORMULATION.md (D.7).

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
        :mod:`analytic.dynamic_stiffness.dofs` (link extensions e_i and transverse offsets a_i in m,
        rotations in rad; the translation of every joint follows from them through the
        links' relative angles); conjugate forces in N and N m. Its natural frequencies are
        those of the manipulator; it is singular at omega = 0 once per pin.
    """
    omega = check_omega(omega)
    dm = dof_map(manipulator, theory)
    s = 1.0 / dm.scale
    return assemble_hat(dm, omega) * s[None, :, None] * s[None, None, :]


# --------------------------------------------------------------------------------------------
# Mode shapes
# --------------------------------------------------------------------------------------------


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
        :func:`analytic.member.basis.member_states`; ``details``: ``multiplicity``, ``residual``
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
    check_modes(modes)
    check_rtol(rtol)
    # thousands of tiny factorisations: a multithreaded BLAS only slows them down
    with one_blas_thread():
        return _natural_modes(manipulator, theory, modes, float(rtol))


def _natural_modes(manipulator: Manipulator, theory: str, modes: int, rtol: float) -> ExactModes:
    plan = make_chain_plan(manipulator, theory)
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
    coef, residual, augmented = mode_shapes(
        dm, theory, roots_arr, mult_arr, flags[:keep], dense=dm.n_dofs <= DENSE_DOFS
    )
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
    check_modes(modes)
    check_rtol(rtol)
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch must be an integer >= 1; got {batch!r}")
    angles = np.asarray(angles_deg, dtype=float)
    plan = make_chain_plan(manipulator, theory)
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
    "natural_modes",
    "sweep_frequencies",
]
