"""The natural frequencies of one chain in one or many postures: estimate, count once, refine.

The dynamic-stiffness solver's root finding, vectorised over postures (a posture map is many
postures of one chain; :func:`analytic.dynamic_stiffness.natural_modes` is one):

1. *Estimates.* Two Rayleigh-Ritz models of exact static shapes
   (:mod:`analytic.dynamic_stiffness.estimates`) give, for every posture, an upper bound on each
   wanted natural frequency and a conservative size of its error (the coarser model's bound less the
   finer one's).
2. *One count.* The Wittrick-Williams count J (:mod:`analytic.dynamic_stiffness.counting`, factored
   link by link, :mod:`analytic.dynamic_stiffness.chain`) is evaluated, in one batch for all
   postures, at a cluster of CLUSTER + 1 points spanning that error just below each bound. Where the
   estimates are as good as they claim, every root is now bracketed between two cluster points
   holding one count and no member pole, and the determinant values at the cluster points
   give a first estimate of it (the root of the cubic through the four points around the
   bracket, accurate to about (cell / distance to the next singularity)^4). Whatever is not
   bracketed so (close or repeated roots, a member pole beside a root, a bound that was not
   one) is split by bisection on J until it is, as without estimates: the count, not the
   estimate, decides what is bracketed, so nothing is missed.
3. *Refinement.* All (posture, root) pairs together, from det B / prod det D_p at five
   points around each estimate (:data:`STENCIL`), the root of the quartic through them kept
   inside the bracket (:func:`_refine`); a first estimate that is poor
   gets a multisection of its bracket first.

Without estimates (a Ritz model too large for the modes asked) the brackets come from a
geometric ladder of counts and bisection.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Literal, NamedTuple, overload

import numpy as np
from numpy.random import default_rng  # imported with the solver, not in its clock

from analytic.dynamic_stiffness.chain import Chain, chain, factor
from analytic.dynamic_stiffness.counting import Count, Determinant, concatenated, make_count
from analytic.dynamic_stiffness.estimates import DOFS_PER_MODE, ChainSpec, estimates
from analytic.dynamic_stiffness.stiffness import (
    MemberEval,
    border,
    evaluate_members,
    members_for_count,
    without_blocks,
)
from analytic.dynamic_stiffness.structure import (
    Geometry,
    Layout,
    assemble,
    geometry,
    layout,
    member_pencil,
    static_reference_omega,
)
from analytic.member.constants import MemberTable, check_shear, member_table, shear_parameter
from analytic.member.wavenumbers import regime_breakpoints
from analytic.probes import measured, pairs, secant_distance
from flexmodes.caching import pure_cache
from flexmodes.errors import SolverError
from flexmodes.model import Manipulator, check_theory

#: A bracket narrower than this (relative to its upper end) that still holds several counts is
#: a repeated root (or a root on a clamped-clamped member frequency): two simple roots that
#: close cannot be told apart in double precision anyway (a few hundred ulps).
REPEAT_RTOL = 1e-14

#: The refinement never asks for a bracket narrower than this relative to the root (4 ulps).
REFINE_RTOL = 8.0 * np.finfo(float).eps

#: Refinement batches before giving up (2 to 5 are needed; a step that leaves its bracket
#: falls back to the midpoint, so 200 reach any precision).
MAX_REFINE = 200

#: A root whose estimated relative accuracy is worse than this (or than the ``rtol`` asked,
#: if looser) is a failure (SolverError); the estimates seen are 1e-16 to 1e-12 (the last
#: stencil step, an upper bound).
FAIL_RTOL = 1e-8

#: Every refined root is checked by the count: J must step by one across
#: root (1 -/+ VERIFY_RTOL). The refinement works on a determinant, which rounding can bend on
#: an ill-conditioned assembled matrix (a 4-link arm with a pin and a 2e7 N m/rad joint: its
#: sign wandered over 1e-8 of the root while the count stayed exact); the count decides. At
#: 1e-11 the count's pivot is far above its rounding for any root the refinement resolves.
VERIFY_RTOL = 1e-11

#: No root is stated more accurate than this (relative): a few ulps of the frequency.
ACCURACY_FLOOR = 4.0 * np.finfo(float).eps

#: A Timoshenko link far shorter than its depth (shear parameter sigma = E I / (k G S L^2)
#: huge) leaves the roots an error that varies smoothly with frequency, which the probes
#: around a root cannot see: measured against mpmath roots (three 20 x 10 mm steel links,
#: the middle one 1e-8 to 1e-11 m long: sigma 2.6e12 to 2.6e18), 1.4e-13, 1.9e-12, 8e-12 and
#: 1.6e-7, where SHEAR_FLOOR eps sigma^(1/4) is 8.4e-13, 2.7e-12, 8.4e-12 and 2.7e-11 (and the
#: probes state 3e-6 for the last). No root is stated more accurate than that.
SHEAR_FLOOR = 3.0

#: Beyond this shear parameter the dynamic-stiffness method refuses the arm (at 2.6e20, a
#: 1e-12 m link 10 mm deep, its factorisation broke down).
MAX_SHEAR = 1e18

#: Smallest relative spacing of the refinement points: well above the rounding level of det B
#: (a few ulps of omega for a well-conditioned root), so that their polynomial is not noise.
PAIR_RTOL = 1e-13

#: The refinement's five points around an estimate, in units of the size of its error: two
#: at the ends of the error's range (where the estimate's error is as claimed or smaller, the
#: points straddle the root), the estimate and two between, equally spaced.
STENCIL = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])

#: A bracket whose first estimate is less certain than this (relative) is multisected into
#: this many parts before the stencil steps.
MULTISECT = 8
MULTISECT_RTOL = 1e-4

#: Newton steps on an interpolating polynomial from its secant (or lower-degree) start.
NEWTON_STEPS = 6

#: Cells of the cluster of counts below each estimate: 8 cells of a span of about 3 times the
#: estimate's error put the cubic's error near (cell / root spacing)^4, 1e-10 and below.
CLUSTER = 8

#: The Ritz bounds are bounds up to their rounding; the top of each cluster sits this much
#: (relative) above its bound besides.
RITZ_MARGIN = 1e-9

#: Smallest relative span of a cluster (a bound whose two models agree to rounding).
SPAN_RTOL = 1e-8

#: Largest finer Ritz model used (its dense eigenproblem costs O(N^3)); beyond it the
#: brackets come from the ladder of counts.
RITZ_MAX_DOFS = 1200

#: Octaves covered by the first, finer pass of the ladder (four points an octave).
FINE_OCTAVES = 16

#: Geometric ladder used to find an upper bound on the wanted frequencies: LADDER points a
#: factor 2 apart, from a frequency far below the links' first clamped-free frequencies.
LADDER = 32

#: Perturbed evaluations of f at each root for the factorisation's error
#: (:func:`_factorisation_error`): every input of the factorisation (member matrices, bodies,
#: springs, joint cosines and sines) times (1 + eps u), u uniform in (-1, 1), fixed seed.
FACTOR_SAMPLES = 6

#: The factorisation's error at a root is stated as this times the root-mean-square shift of
#: f's zero over the FACTOR_SAMPLES perturbations. Against mpmath roots of the four arms of
#: tests/analytic/test_accuracy.py on which the stated accuracy once fell short (a hair
#: between two tubes; two-link Euler-Bernoulli, three-link inextensible arms of the long
#: fuzz) the true error was 0.3 to 1.3 times that shift's standard deviation (16 samples);
#: six samples estimate it to within a factor 2 nine times in ten.
FACTOR_GRADING = 4.0

#: Relative steps of the central difference that gives f's slope at a root (the larger one
#: that brackets the root alone, no regime breakpoint inside, at most an eighth of the
#: distance to the next root): its truncation and the rounding of f are both far below
#: FACTOR_GRADING's slack.
SLOPE_STEPS = np.array([1e-6, 1e-8])

#: A root refined on the assembled matrix whose stated accuracy (its refinement's, its probes')
#: exceeds this many times the chain's bound, and FACTOR_SWITCH_FLOOR, is refined again on the
#: chain. Both are wide: the bounds are estimates that move with the last bits of f (a worker
#: process's memory alignment changes numpy's summation order), and a decision taken near its
#: threshold would make the same arm's roots differ by their two factorisations' disagreement
#: between processes (the serial and the cluster sweeps of tests/validation/test_distributed.py
#: were 3.6e-15 apart at a factor of 4 and no floor); where it is taken the ratio was 100
#: (three_link_industrial, inextensible, mode 9).
FACTOR_SWITCH = 30.0
FACTOR_SWITCH_FLOOR = 3e-14

#: Seed of the perturbations: the same request states the same accuracy on every run.
FACTOR_SEED = 20261221


# --------------------------------------------------------------------------------------------
# ChainPlan: everything about a chain that no posture and no frequency changes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PostureFree:
    """What a :class:`ChainPlan` holds that no posture changes: a function of the links, the
    joint stiffnesses and the theory alone (cached, :func:`_posture_free`; arrays read-only).

    Attributes
    ----------
    table : MemberTable
    spec : ChainSpec
    lay : Layout
    k0, m1 : ndarray, shape (n, 6, 6)
        Static stiffness and mass (-dK/d(omega^2) at 0) of every member on its deformation
        coordinates (:func:`analytic.dynamic_stiffness.structure.member_pencil`): they size the DOF
        scaling.
    w_ref : float
        The links' smallest first clamped-free bending frequency, rad/s.
    breakpoints : ndarray
        Where some member's bending basis changes regime, rad/s (the determinant of the
        refinement jumps there by a positive factor).
    floor : float
        No root is stated more accurate than this (relative): ACCURACY_FLOOR, or more for a
        link far shorter than its depth (SHEAR_FLOOR).
    """

    table: MemberTable
    spec: ChainSpec
    lay: Layout
    k0: np.ndarray
    m1: np.ndarray
    w_ref: float
    breakpoints: np.ndarray
    floor: float


@dataclass(frozen=True)
class ChainPlan(PostureFree):
    """The posture-independent data of one manipulator under one theory: the
    :class:`PostureFree` part and

    Attributes
    ----------
    manipulator : Manipulator
    theory : str
    zero : int
        Rigid-body modes (pins).
    """

    manipulator: Manipulator
    theory: str
    zero: int


def make_chain_plan(manipulator: Manipulator, theory: str) -> ChainPlan:
    """The :class:`ChainPlan` of ``manipulator`` under ``theory``.

    Everything but the manipulator itself depends on its links and joint stiffnesses only
    (not on its posture): that part is cached (:func:`_posture_free`), so that a repeated
    solve, or every batch of a posture map, shares it.
    """
    check_theory(theory)
    joint_k = tuple(None if j.is_rigid else float(j.stiffness) for j in manipulator.joints)
    fixed = _posture_free(manipulator.links, joint_k, theory)
    shared = {f.name: getattr(fixed, f.name) for f in fields(PostureFree)}
    return ChainPlan(manipulator=manipulator, theory=theory, zero=manipulator.n_pins, **shared)


#: Posture-free parts of this many (links, joint stiffnesses, theory) kept: a few kB each
#: (the member table, the layout and two 6 x 6 matrices a member).
PLAN_CACHE_SIZE = 32


@pure_cache(maxsize=PLAN_CACHE_SIZE)
def _posture_free(links: tuple, joint_k: tuple, theory: str) -> PostureFree:
    """The :class:`PostureFree` part of the plan of ``links`` with joint stiffnesses
    ``joint_k`` (None rigid) under ``theory``, cached on these frozen inputs
    (:func:`flexmodes.caching.pure_cache`)."""
    table = member_table(links, theory)
    check_shear(
        table,
        MAX_SHEAR,
        "dynamic-stiffness",
        "model the link as a rigid joint body, or use the Euler-Bernoulli theory",
    )
    spec = ChainSpec(
        table=table,
        tip_mass=np.array([link.tip_mass for link in links]),
        tip_inertia=np.array([link.tip_inertia for link in links]),
        joint_k=joint_k,
    )
    k0, m1 = member_pencil(
        table.L, table.EI, table.ES, table.kGS, table.rhoS, table.rhoI, table.axially_rigid
    )
    lay = layout(table.n, table.axially_rigid, joint_k)
    breakpoints = np.unique(
        np.concatenate([[]] + [regime_breakpoints(table.member(i)) for i in range(table.n)])
    )
    # shared by every later solve of these links: nothing may write into them (member_table
    # and layout make their own arrays read-only)
    for arr in (spec.tip_mass, spec.tip_inertia, k0, m1, breakpoints):
        arr.setflags(write=False)
    return PostureFree(
        table=table,
        spec=spec,
        lay=lay,
        k0=k0,
        m1=m1,
        w_ref=static_reference_omega(table.L, table.EI, table.rhoS),
        breakpoints=breakpoints,
        floor=max(
            ACCURACY_FLOOR,
            SHEAR_FLOOR * np.finfo(float).eps * float(np.max(shear_parameter(table))) ** 0.25,
        ),
    )


@dataclass(frozen=True)
class Postures:
    """The posture-dependent data of P postures of one plan.

    Attributes
    ----------
    angles : ndarray, shape (P, n - 1)
        theta_2 ... theta_n, degrees.
    chain : Chain
        The link-by-link factorisation's data, cos/sin of shape (n, P).
    geo : Geometry
        The assembly operators on physical DOFs.
    scale : ndarray, shape (P, N)
        DOF scaling q = scale * q_hat: 1 / sqrt of the size of each DOF's diagonal entry of K,
        static (K(0)) or, where there is none (a pinned rotation), inertial (w_ref^2 times
        the mass).
    g_hat : ndarray, shape (P, n, 6, N)
        Deformation coordinates of the members from the scaled DOFs.
    springs_hat : ndarray, shape (P, N)
    bodies_hat : ndarray, shape (P, N, N)
        The joint springs and lumped bodies on the scaled DOFs.
    """

    angles: np.ndarray
    chain: Chain
    geo: Geometry
    scale: np.ndarray
    g_hat: np.ndarray
    springs_hat: np.ndarray
    bodies_hat: np.ndarray

    @property
    def count(self) -> int:
        """Number of postures P."""
        return self.angles.shape[0]


def make_postures(plan: ChainPlan, angles_deg: np.ndarray) -> Postures:
    """The :class:`Postures` of ``plan`` at ``angles_deg`` (P, n - 1), degrees."""
    angles = np.asarray(angles_deg, dtype=float)
    spec = plan.spec
    geo = geometry(plan.lay, spec.table.L, spec.tip_mass, spec.tip_inertia, angles)
    rel = geo.relative
    stiff = np.einsum("pnaj,nab,pnbj->pj", rel, plan.k0, rel) + plan.lay.springs[None]
    mass = np.einsum("pnaj,nab,pnbj->pj", rel, plan.m1, rel)
    mass += np.einsum("pjj->pj", geo.bodies)
    size = np.maximum(np.abs(stiff), plan.w_ref**2 * np.abs(mass))
    if not np.all(size > 0):
        bad = sorted({plan.lay.labels[j] for j in np.argwhere(~(size > 0))[:, 1]})
        raise ValueError(f"dynamic stiffness has no diagonal at DOFs {bad}")
    scale = 1.0 / np.sqrt(size)
    return Postures(
        angles=angles,
        chain=chain(plan.manipulator, plan.theory, angles),
        geo=geo,
        scale=scale,
        g_hat=rel * scale[:, None, None, :],
        springs_hat=plan.lay.springs[None] * scale**2,
        bodies_hat=geo.bodies * scale[:, :, None] * scale[:, None, :],
    )


# --------------------------------------------------------------------------------------------
# Evaluations
# --------------------------------------------------------------------------------------------


def dense_determinant(
    ps: Postures,
    members: MemberEval,
    omega: np.ndarray,
    post: np.ndarray,
    mask: np.ndarray,
) -> Determinant:
    """Sign and log |det| (and the inertia) of the assembled, bordered dynamic stiffness at
    each frequency.

    The matrix is that of :func:`analytic.dynamic_stiffness.bordered.bordered` (the member blocks of
    ``mask`` in bordered form), in one size for the whole batch: every block bordered at
    some frequency of the batch has its rows, filled with the decoupled [[I, 0], [0, -I]]
    where it is not bordered. Its determinant comes from LU with partial pivoting (LAPACK
    ``dgetrf``, all matrices in one call), backward stable like the Bunch-Kaufman LDL^T of
    the count, which the refinement does not need.

    Parameters
    ----------
    ps : Postures
    members : MemberEval
        The members at ``omega``.
    omega : ndarray, shape (m,)
    post : ndarray of int, shape (m,)
        Posture of each frequency.
    mask : ndarray of bool, shape (m, n, 2)
        Blocks (axial, bending) to border.
    Returns
    -------
    Determinant
        ``sign``, ``logabs`` (f = det B / prod det D_p, which changes sign at the roots
        only), ``sign_k`` ((-1)^s{K}), each (m,), and ``near`` (the members' blocks near a
        pole).
    """
    m = omega.size
    g = ps.g_hat[post]  # (m, n, 6, N)
    ndof = g.shape[-1]
    local = without_blocks(members.local_rel, mask) if mask.any() else members.local_rel
    springs = ps.springs_hat[post][:, :, None] * np.eye(ndof)[None]
    k = assemble(local, g, springs=springs, bodies=ps.bodies_hat[post], omega=omega)
    used = mask.any(axis=0)  # (n, 2)
    kinds = [(kind, np.flatnonzero(used[:, kind])) for kind in (1, 0) if used[:, kind].any()]
    if not kinds:
        sign, logabs = np.linalg.slogdet(k)
        return Determinant(sign=sign, logabs=logabs, sign_k=sign, near=members.near)
    shift = sum(idx.size * (4 if kind == 1 else 2) for kind, idx in kinds)
    total = ndof + 2 * shift
    out = np.zeros((m, total, total))
    out[:, :ndof, :ndof] = k
    offset = ndof
    d_sign = np.ones(m)
    d_log = np.zeros(m)
    for kind, idx in kinds:
        bd = border(members, idx, kind)
        size = bd.rows.size
        on = mask[:, idx, kind]  # (m, nb)
        d_sign *= np.prod(np.where(on, bd.d_sign, 1.0), axis=1)
        d_log += np.sum(np.where(on, bd.d_log, 0.0), axis=1)
        gp = bd.coupling(g[:, idx]) * on[:, :, None, None]  # (m, nb, k, N)
        base = offset + 2 * size * np.arange(idx.size)  # (nb,)
        full = base[:, None] + np.arange(2 * size)[None, :]  # (nb, 2 k)
        lam = base[:, None] + size + np.arange(size)[None, :]  # (nb, k)
        out[:, full[:, :, None], full[:, None, :]] = bd.matrix(on)
        ndofs = np.arange(ndof)
        out[:, lam[:, :, None], ndofs[None, None, :]] = -gp
        out[:, ndofs[None, None, :], lam[:, :, None]] = -gp
        offset += 2 * size * idx.size
    sign, logabs = np.linalg.slogdet(out)
    # the bordered (or filler) rows add inertia (k, k) each: s{K} = neg(B) - shift
    sign_k = sign * (1.0 if shift % 2 == 0 else -1.0)
    return Determinant(sign=sign * d_sign, logabs=logabs - d_log, sign_k=sign_k, near=members.near)


class Counter:
    """Evaluates the count (and det) at batches of frequencies of P postures, tallying the
    work.

    Parameters
    ----------
    plan : ChainPlan
    ps : Postures
    dense : bool
        Refine on the assembled (bordered) matrix instead of the link-by-link
        factorisation: for short chains, where its pivoting keeps every member's rounding at
        its own scale (the fixed tip-first order of the chain factorisation can lose up to
        1e-12 on extreme stiffness contrasts).
    """

    def __init__(self, plan: ChainPlan, ps: Postures, dense: bool) -> None:
        self.plan = plan
        self.ps = ps
        self.dense = dense
        self.batches = 0
        self.frequencies = 0

    def _run(self, omega, post, mask, refine: bool) -> Determinant:
        table = self.plan.table
        if refine:
            # f, not J, is wanted: the trial frequencies stay where they are
            members = evaluate_members(table, omega)
            use = members.near if mask is None else mask
        else:
            omega, members, use = members_for_count(table, omega, mask)
        if refine and self.dense:
            return dense_determinant(self.ps, members, omega, post, use)
        s, sign, logabs, _, _ = factor(self.ps.chain, omega, members, use, posture=post)
        return make_count(members.counts, members.near, use, s, sign, logabs)

    @overload
    def __call__(
        self,
        omega: np.ndarray,
        post: np.ndarray,
        mask: np.ndarray | None = None,
        *,
        refine: Literal[False] = False,
    ) -> Count: ...

    @overload
    def __call__(
        self,
        omega: np.ndarray,
        post: np.ndarray,
        mask: np.ndarray | None = None,
        *,
        refine: bool,
    ) -> Determinant: ...

    def __call__(
        self,
        omega: np.ndarray,
        post: np.ndarray,
        mask: np.ndarray | None = None,
        *,
        refine: bool = False,
    ) -> Determinant:
        """J, member counts, sign and log |f|, sign of det K and the blocks near a pole at
        ``omega`` (m,) of postures ``post`` (m,); with ``refine`` only what the refinement
        needs (no J), from the dense matrix on short chains."""
        self.batches += 1
        self.frequencies += omega.size
        # a bounded number of frequencies at a time, so that the work arrays stay within
        # CHUNK_BYTES however many roots are wanted
        per = frequency_bytes(self.plan.table.n, self.ps.g_hat.shape[-1], refine and self.dense)
        step = max(1, int(CHUNK_BYTES // per))
        if omega.size <= step:
            return self._one(omega, post, mask, refine)
        parts = [
            self._one(
                omega[a : a + step],
                post[a : a + step],
                None if mask is None else mask[a : a + step],
                refine,
            )
            for a in range(0, omega.size, step)
        ]
        return concatenated(parts)

    def _one(self, omega, post, mask, refine: bool) -> Determinant:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            out = self._run(omega, post, mask, refine)
            bad = ~(np.isfinite(out.logabs) | (out.logabs == -np.inf))
            if np.any(bad):
                # a trial frequency exactly on a member pole: step off it by a few ulps
                omega = np.where(bad, omega * (1.0 + 4.0 * np.finfo(float).eps), omega)
                out = self._run(omega, post, mask, refine)
        return out


#: Work arrays of one batch of count or determinant evaluations are kept below about this
#: many bytes: the batch is split into chunks of frequencies (:func:`frequency_bytes` each).
CHUNK_BYTES = 64 * 2**20


def memory_bytes(n: int, n_dofs: int, modes: int, dense: bool) -> int:
    """Estimated peak bytes of the root search for ``modes`` of an n-link chain with
    ``n_dofs`` DOFs, refined on the assembled matrix where ``dense`` (one posture; shapes not
    included, see :func:`analytic.shapes.memory_bytes`).

    The terms: a counter chunk (CHUNK_BYTES at most); the trial frequencies a batch holds
    (about 16 a mode: clusters, refinement, probes) with their counts, member counts and
    masks; the Rayleigh-Ritz estimates where they are built (their pencils up to
    RITZ_MAX_DOFS square, ten work copies, and the pieces' operators); the posture's
    operators (n x 6 x N, six copies) and bodies (N x N, three); the roots' members, end
    states and stages (about 12 kB a member and mode).
    """
    chunk = min(CHUNK_BYTES, 16 * modes * frequency_bytes(n, n_dofs, dense))
    batch = 16 * modes * (40 * n + 96)
    ritz = 0
    if _ritz_small_enough(modes):
        dofs = min(RITZ_MAX_DOFS, 8 * (modes + 2) + 3 * n)
        ritz = 8 * (10 * dofs * dofs + 3 * 6 * dofs * dofs // 3)
    geometry = 8 * (6 * 6 * n * n_dofs + 3 * n_dofs * n_dofs)
    roots = 12288 * n * modes
    return int(chunk + batch + ritz + geometry + roots)


def frequency_bytes(n: int, n_dofs: int, dense: bool) -> int:
    """Bytes of work arrays per trial frequency of one evaluation of an n-link chain with
    ``n_dofs`` DOFs: the members (their stiffness, end matrices and basis states, about
    3 kB a member) and the link-by-link factorisation (about 20 kB, one link at a time), or,
    ``dense``, the assembled bordered matrix (at most N + 12 n square, a few copies) and the
    members' gather operators (n x 6 x N)."""
    members = 3072 * n
    if dense:
        total = n_dofs + 12 * n
        return members + 8 * (4 * total * total + 2 * 6 * n * n_dofs)
    return members + 20480


# --------------------------------------------------------------------------------------------
# Brackets
# --------------------------------------------------------------------------------------------


@dataclass
class Points:
    """All trial frequencies of all postures evaluated so far, sorted by (posture, omega)."""

    omega: np.ndarray  # (K,)
    post: np.ndarray  # (K,) int
    j: np.ndarray  # (K,) int
    members: np.ndarray  # (K, n, 2) int
    sign: np.ndarray  # (K,)
    logabs: np.ndarray  # (K,)
    near: np.ndarray  # (K, n, 2) bool


def _monotone(values: np.ndarray, post: np.ndarray) -> np.ndarray:
    """Counts made non-decreasing along axis 0 within each posture (sorted by posture).

    Counts can only be wrong within a few ulps of a root or of a member pole (where J0 and s
    jump at rounding-shifted places): an isolated value out of line with both neighbours is
    replaced by their median, then any remaining dip is lifted.
    """
    v = values.copy()
    if v.shape[0] >= 3:
        left, mid, right = v[:-2], v[1:-1], v[2:]
        same = (post[:-2] == post[1:-1]) & (post[1:-1] == post[2:])
        same = same.reshape((-1,) + (1,) * (v.ndim - 1))
        spike = same & ((mid > right) | (mid < left))
        med = np.median(np.stack([left, mid, right]), axis=0).astype(v.dtype)
        v[1:-1] = np.where(spike & (left <= right), med, mid)
    big = int(np.abs(v).max(initial=0)) + 1
    offset = (post * big).reshape((-1,) + (1,) * (v.ndim - 1))
    return np.maximum.accumulate(v + offset, axis=0) - offset


def _merge(points: Points, omega, post, ev: Count) -> Points:
    om = np.concatenate([points.omega, omega])
    pp = np.concatenate([points.post, post])
    order = np.lexsort((om, pp))
    om, pp = om[order], pp[order]

    def cat(a, b):
        return np.concatenate([a, b], axis=0)[order]

    return Points(
        omega=om,
        post=pp,
        j=_monotone(cat(points.j, ev.j), pp),
        members=_monotone(cat(points.members, ev.members), pp),
        sign=cat(points.sign, ev.sign),
        logabs=cat(points.logabs, ev.logabs),
        near=cat(points.near, ev.near),
    )


def _origin(count: int, n: int, zero: int) -> Points:
    """omega = 0 of every posture, with J = the rigid-body modes."""
    return Points(
        omega=np.zeros(count),
        post=np.arange(count),
        j=np.full(count, zero),
        members=np.zeros((count, n, 2), dtype=int),
        sign=np.full(count, np.nan),
        logabs=np.full(count, np.nan),
        near=np.zeros((count, n, 2), dtype=bool),
    )


def _clusters(plan: ChainPlan, ps: Postures, wanted: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Trial frequencies just below the Ritz bounds of the wanted flexible modes: (omega,
    posture), or None when the finer Ritz model would be too large."""
    spec = plan.spec
    count = wanted
    if not _ritz_small_enough(count):
        return None
    shift = (plan.w_ref / 8.0) ** 2
    est = estimates(spec, ps.angles, count, shift, max_dofs=RITZ_MAX_DOFS)
    if est is None or est.upper.shape[1] < count:
        return None
    up = est.upper[:, plan.zero : count]
    spread = np.maximum(est.spread[:, plan.zero : count], 0.0)
    rnd = est.rounding[:, plan.zero : count]
    top = up * (1.0 + RITZ_MARGIN) + 4.0 * rnd
    span = spread + 4.0 * rnd + SPAN_RTOL * up
    frac = np.linspace(0.0, 1.0, CLUSTER + 1)
    pts = top[:, :, None] - span[:, :, None] * frac[None, None, :]
    pts = np.maximum(pts, 1e-3 * top[:, :, None])
    post = np.broadcast_to(np.arange(ps.count)[:, None, None], pts.shape)
    return pts.reshape(-1), post.reshape(-1)


def _ritz_small_enough(count: int) -> bool:
    """Whether the coarser Ritz model for ``count`` modes fits in RITZ_MAX_DOFS (the finer
    one is at least twice its size)."""
    return 2.0 * DOFS_PER_MODE * (count + 2) <= RITZ_MAX_DOFS


def _ladder(counter: Counter, points: Points, wanted: int, start: np.ndarray) -> Points:
    """Extend the points of every posture whose top count is below ``wanted`` upwards by a
    geometric ladder from ``start`` (P,) until it is not (the first pass four points an octave
    over FINE_OCTAVES octaves, then one an octave)."""
    for attempt in range(40):
        last = np.r_[np.flatnonzero(np.diff(points.post)), points.post.size - 1]
        todo = np.flatnonzero(points.j[last] < wanted)
        if todo.size == 0:
            return points
        if attempt == 0:
            steps = 2.0 ** (np.arange(4 * FINE_OCTAVES) / 4.0)
        else:
            start = points.omega[last] * 2.0
            steps = 2.0 ** np.arange(LADDER)
        om = (start[todo][:, None] * steps[None, :]).reshape(-1)
        post = np.repeat(todo, steps.size)
        ev = counter(om, post)
        points = _merge(points, om, post, ev)
    raise SolverError(
        "analytic",
        f"fewer than {wanted} natural frequencies below {float(points.omega.max()):.3e} rad/s",
    )


def _bracket(counter: Counter, points: Points, wanted: int) -> Points:
    """Split every cell holding a count jump (below ``wanted``) until each holds one count and
    no member pole, or is narrower than REPEAT_RTOL."""
    while True:
        a, b = points.omega[:-1], points.omega[1:]
        ja, jb = points.j[:-1], points.j[1:]
        same_post = points.post[:-1] == points.post[1:]
        jumps = same_post & (jb > ja) & (ja < wanted)
        same_members = np.all(points.members[:-1] == points.members[1:], axis=(1, 2))
        simple = jumps & (jb - ja == 1) & same_members
        narrow = (b - a) <= REPEAT_RTOL * b
        split = jumps & ~simple & ~narrow
        if not np.any(split):
            return points
        idx = np.flatnonzero(split)
        c = (jb - ja)[idx]
        # several counts: 4 c + 3 interior points; one count with a member pole inside: 3
        per = np.where(c >= 2, np.minimum(4 * c + 3, 256), 3)
        owner = np.repeat(np.arange(idx.size), per)
        rank = np.arange(owner.size) - np.repeat(np.cumsum(per) - per, per) + 1
        frac = rank / (per[owner] + 1.0)
        new = a[idx][owner] + frac * (b[idx] - a[idx])[owner]
        post = points.post[idx][owner]
        ev = counter(new, post)
        points = _merge(points, new, post, ev)


# --------------------------------------------------------------------------------------------
# Refinement
# --------------------------------------------------------------------------------------------


def _poly_root(xs, fs, x0, lo, hi):
    """Root in [lo, hi] of the polynomial through the samples (xs, fs), shape (r, d + 1), by
    Newton from x0 (clipped to [lo, hi]); NaN where the samples are not finite (an
    overflowing ratio of determinants) or nearly coincident (a singular Vandermonde matrix).
    The abscissae are scaled to [0, 1] over the samples."""
    d = xs.shape[1]
    base = xs[:, 0]
    width = xs[:, -1] - xs[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (xs - base[:, None]) / width[:, None]
        gaps = np.diff(t, axis=1)
        spread = gaps.min(axis=1) / gaps.max(axis=1)
    bad = ~np.all(np.isfinite(fs) & np.isfinite(t), axis=1) | ~(spread > 1e-3)
    if np.any(bad):
        t = np.where(bad[:, None], np.linspace(0.0, 1.0, d)[None, :], t)
        fs = np.where(bad[:, None], 1.0, fs)
        width = np.where(bad, 1.0, width)
    v = np.vander(t.reshape(-1), d).reshape(t.shape[0], d, d)
    c = np.linalg.solve(v, fs[:, :, None])[:, :, 0]  # highest power first
    c[bad] = np.nan
    u_lo, u_hi = (lo - base) / width, (hi - base) / width
    u = np.clip((x0 - base) / width, u_lo, u_hi)
    # Newton from a start within the polynomial's near-linear range (the caller's secant or a
    # lower-degree root): a few steps reach rounding
    for _ in range(NEWTON_STEPS):
        p = c[:, 0].copy()
        dp = np.zeros_like(p)
        for j in range(1, d):
            dp = dp * u + p
            p = p * u + c[:, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip(u - p / dp, u_lo, u_hi)
    u = np.where(bad, np.nan, u)
    return base + u * width


def _window(om, logabs, near, members, post, k, width, first):
    """Indices (r, width) of ``width`` consecutive points starting at ``first`` (r,) and
    whether they are usable around cell k: inside the arrays, one posture, one bordering, no
    member pole among them, finite determinants."""
    idx = first[:, None] + np.arange(width)[None, :]
    ok = (idx >= 0).all(axis=1) & (idx < om.size).all(axis=1)
    idx = np.clip(idx, 0, om.size - 1)
    ok &= np.all(post[idx] == post[k][:, None], axis=1)
    ok &= np.all(near[idx] == near[k][:, None], axis=(1, 2, 3))
    ok &= np.all(members[idx] == members[k][:, None], axis=(1, 2, 3))
    ok &= np.all(np.isfinite(logabs[idx]), axis=1)
    return idx, ok


def _fit(om, sign, logabs, near, members, post, k, x0, width):
    """The root in cell k of the polynomial through ``width`` consecutive points around it (the
    most central usable window), or NaN."""
    lo, hi = om[k], om[k + 1]
    out = np.full(k.size, np.nan)
    left = (width - 2) // 2
    for shift in sorted(range(-left, width - 1 - left), key=abs):
        todo = np.isnan(out)
        if not todo.any():
            break
        idx, ok = _window(om, logabs, near, members, post, k, width, k - left + shift)
        sel = np.flatnonzero(todo & ok)
        if sel.size == 0:
            continue
        fs = sign[idx[sel]] * np.exp(logabs[idx[sel]] - logabs[k[sel]][:, None])
        root = _poly_root(om[idx[sel]], fs, x0[sel], lo[sel], hi[sel])
        fine = np.isfinite(root) & (root > lo[sel]) & (root < hi[sel])
        out[sel[fine]] = root[fine]
    return out


def _estimate(om, sign, logabs, near, members, post, k):
    """First estimates of the roots in cells (om[k], om[k + 1]) (k shape (r,)) from the
    evaluated points around them: the secant of the cell's ends, the cubic through four and
    the quintic through six consecutive points of the same posture around the cell that share
    their bordering and member counts (no pole among them).

    Formulation: docs/FORMULATION.md (R.5).

    Returns
    -------
    x, err : ndarray, shape (r,)
        The best estimate (quintic, else cubic, else secant, else the midpoint) and a size of
        its error: the difference to the next poorer one (an overestimate, the poorer one's
        error), or half the cell.
    """
    lo, hi = om[k], om[k + 1]
    eps = np.finfo(float).eps
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        consistent = np.all(near[k] == near[k + 1], axis=(1, 2)) & np.isfinite(
            logabs[k] + logabs[k + 1]
        )
        ratio = sign[k + 1] * sign[k] * np.exp(logabs[k + 1] - logabs[k])
        secant = lo + (hi - lo) / (1.0 - ratio)
        good = consistent & np.isfinite(secant) & (secant > lo) & (secant < hi)
        x = np.where(good, secant, 0.5 * (lo + hi))
        err = 0.5 * (hi - lo)
        cubic = _fit(om, sign, logabs, near, members, post, k, x, 4)
        quintic = _fit(
            om, sign, logabs, near, members, post, k, np.where(np.isnan(cubic), x, cubic), 6
        )
        has3, has5 = np.isfinite(cubic) & good, np.isfinite(quintic) & good
        err = np.where(has3, np.abs(cubic - x), err)
        x = np.where(has3, cubic, x)
        err = np.where(has3 & has5, np.abs(quintic - cubic), err)
        x = np.where(has3 & has5, quintic, x)
        err = np.maximum(err, 4.0 * eps * hi)
    return x, err


class Brackets(NamedTuple):
    """The brackets of simple roots, one row each, shape (r,) (``mask`` (r, n, 2)).

    Attributes
    ----------
    post : ndarray of int
        Posture of each root.
    lo, hi : ndarray
        Brackets, rad/s.
    j_lo : ndarray of int
        The count J at lo (J at hi is j_lo + 1).
    x, err : ndarray
        First estimates of the roots and the size of their errors, rad/s.
    s_lo : ndarray of int
        s{K} at lo (its parity is the sign of det K left of the root).
    mask : ndarray of bool
        Blocks near a pole at either end of the bracket (bordered throughout).
    """

    post: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    j_lo: np.ndarray
    x: np.ndarray
    err: np.ndarray
    s_lo: np.ndarray
    mask: np.ndarray

    def take(self, idx: np.ndarray) -> Brackets:
        """The brackets ``idx``."""
        return Brackets(*(a[idx] for a in self))


def _refine(counter: Counter, brackets: Brackets, rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Refine the simple root in each bracket (lo, hi) to the relative tolerance ``rtol``.

    Formulation: docs/FORMULATION.md (R.6, W.6).

    The function is f = det B / prod det D_p (:func:`analytic.dynamic_stiffness.bordered.evaluate`),
    B the assembled matrix with *every* bending block, and the axial blocks near a pole, in
    bordered form. Why every bending block: K sums the members' stiffnesses into shared DOFs;
    where one member is far stiffer than the motion it takes part in (a stout link moving
    rigidly, a massive one held nearly still at high frequency), K's rounding is that
    member's scale, and a root found on K can be off by eps times the stiffness contrast
    (1e-12 to 1e-10 seen on extreme chains). Bordered, each member enters B through its own,
    separately scaled D and H = D^T F, so that B's rounding perturbs every member only
    relative to its own size (and the bordered rows are a few small blocks: they cost
    little). (The axial blocks, in closed form on (U0, e), need no bordering.) Dividing by
    det D_p removes the zeros det B has at the bordered blocks' poles: f changes sign at the
    roots only, and the bracket holds one root and no pole.

    Each batch evaluates f at five points around every root's estimate x, x + h STENCIL with
    h the size of the estimate's error (at least PAIR_RTOL, the rounding level of f): the
    signs of det K there (whose sign (-1)^s does not depend on the bordering) shrink the
    bracket, and the root of the quartic through the five values is the next estimate. Its
    error is bounded, generously, by its distance to the root of the cubic through the four
    outer points, which moves by the middle point's departure from the cubic: the cubic's
    truncation error and the rounding of f both; a root is accepted when that bound, or its
    bracket, is below ``rtol`` relative. Where the points straddle the root the quartic's
    error is about h^5 and its sensitivity to the rounding of f that rounding itself, so that
    one batch from an estimate good to 1e-6 is usually enough. A root whose
    first estimate is poorer than MULTISECT_RTOL has its bracket multisected into MULTISECT
    parts first (and starts from the polynomials through the samples around the sign
    change).

    Parameters
    ----------
    counter : Counter
    brackets : Brackets
    rtol : float

    Returns
    -------
    roots, accuracy : ndarray, shape (r,)
        The roots (rad/s) and their estimated relative accuracy: the final relative bracket
        width, or the error bound where that is smaller.
    """
    post, s_lo = brackets.post, brackets.s_lo
    r = post.size
    if r == 0:
        return np.zeros(0), np.zeros(0)
    n = counter.plan.table.n
    eps = np.finfo(float).eps
    lo, hi, x, err, mask = (
        a.copy() for a in (brackets.lo, brackets.hi, brackets.x, brackets.err, brackets.mask)
    )
    mask[:, :, 1] = True
    sign_lo = np.where(s_lo % 2 == 0, 1.0, -1.0)
    tol = max(rtol, REFINE_RTOL)
    multi = err > MULTISECT_RTOL * x
    done = np.zeros(r, dtype=bool)
    tiny = np.zeros(r, dtype=int)
    accuracy = (hi - lo) / hi
    frac = np.linspace(0.0, 1.0, MULTISECT + 1)
    width = STENCIL.size
    rows4 = None
    for _ in range(MAX_REFINE):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        ms = act[multi[act]]
        pr = act[~multi[act]]
        pts_ms = lo[ms, None] + (hi - lo)[ms, None] * frac[None, :]
        pts_ms[:, -1] = hi[ms]
        xa = x[pr]
        floor = np.maximum(PAIR_RTOL * xa, 4.0 * eps * xa)
        span = np.minimum(np.maximum(err[pr], floor), 0.45 * (hi[pr] - lo[pr]))
        at_floor = span <= 1.01 * floor
        centre = np.clip(xa, lo[pr] + 1.01 * span, hi[pr] - 1.01 * span)
        pts = centre[:, None] + span[:, None] * STENCIL[None, :]
        k_ms = pts_ms.size
        om = np.concatenate([pts_ms.reshape(-1), pts.reshape(-1)])
        posts = np.concatenate([np.repeat(post[ms], MULTISECT + 1), np.repeat(post[pr], width)])
        masks = np.concatenate(
            [np.repeat(mask[ms], MULTISECT + 1, axis=0), np.repeat(mask[pr], width, axis=0)]
        )
        ev = counter(om, posts, masks, refine=True)
        if ms.size:
            _multisection_step(ev, k_ms, ms, pts_ms, sign_lo, lo, hi, x, err, mask, accuracy, n)
            multi[ms] = False
        if pr.size == 0:
            continue
        k2 = pr.size
        rows4 = np.arange(k2)
        sk = ev.sign_k[k_ms:].reshape(k2, width)
        fsgn = ev.sign[k_ms:].reshape(k2, width)
        flog = ev.logabs[k_ms:].reshape(k2, width)
        near = ev.near[k_ms:].reshape(k2, width, n, 2)
        left = sk == sign_lo[pr][:, None]
        nl = left.sum(axis=1)
        # in exact arithmetic the points left of the root come first
        monotone = np.all(left == (np.arange(width)[None, :] < nl[:, None]), axis=1)
        new_lo = np.where(nl > 0, pts[rows4, np.maximum(nl - 1, 0)], lo[pr])
        new_hi = np.where(nl < width, pts[rows4, np.minimum(nl, width - 1)], hi[pr])
        # (a simple bracket holds one root and no pole: signs out of order are rounding, and
        # the root is within the stencil)
        new_lo = np.where(monotone, new_lo, pts[:, 0])
        new_hi = np.where(monotone, new_hi, pts[:, -1])
        lo[pr], hi[pr] = new_lo, new_hi
        with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
            fs = fsgn * np.exp(flog - flog[:, :1])
            # start: the secant of the two points around the sign change (else the estimate)
            cell = np.clip(nl - 1, 0, width - 2)
            fa, fb = fs[rows4, cell], fs[rows4, cell + 1]
            xa_, xb_ = pts[rows4, cell], pts[rows4, cell + 1]
            start = xa_ - fa * (xb_ - xa_) / (fb - fa)
            start = np.where(np.isfinite(start), start, xa)
            x_c = _poly_root(pts, fs, np.clip(start, new_lo, new_hi), new_lo, new_hi)
            # the cubic through the four outer points: the quartic's root moves from its root
            # by the middle point's departure from the cubic, truncation and rounding of f
            outer = np.array([0, 1, 3, 4])
            x_q = _poly_root(pts[:, outer], fs[:, outer], x_c, new_lo, new_hi)
        # the error bound holds where the points straddle the root (an interpolation); an
        # extrapolation only gives the next estimate
        straddle = ~monotone | ((nl > 0) & (nl < width))
        valid = np.isfinite(x_c) & (x_c > new_lo) & (x_c < new_hi) & np.isfinite(x_q)
        bracket = new_hi - new_lo
        x_new = np.where(valid, x_c, 0.5 * (new_lo + new_hi))
        bound = np.where(
            valid & straddle, np.maximum(np.abs(x_c - x_q), eps * x_new), 0.5 * bracket
        )
        x[pr] = x_new
        moved = np.abs(x_new - xa)
        err[pr] = np.where(
            valid, np.where(straddle, 4.0 * bound, np.maximum(2.0 * moved, span)), 0.5 * bracket
        )
        grown = np.any(near & ~mask[pr][:, None], axis=(1, 2, 3))
        mask[pr] |= near.any(axis=1)
        # a stencil at the rounding level of f twice in a row: converged as far as the problem
        # allows
        tiny[pr] = np.where(at_floor, tiny[pr] + 1, 0)
        done[pr] = (
            (bracket <= tol * new_hi) | (valid & (bound <= tol * x_new)) | (tiny[pr] >= 2)
        ) & ~grown
        accuracy[pr] = np.maximum(np.minimum(bracket, bound), eps * x_new) / x_new
    return x, accuracy


def _misplaced(counter, brackets: Brackets, roots, rel) -> np.ndarray:
    """Which refined roots the count does not confirm: J must be j_lo just below the root and
    j_lo + 1 just above it (within VERIFY_RTOL, or the claimed accuracy if looser).

    Formulation: docs/FORMULATION.md (R.6).
    """
    if roots.size == 0:
        return np.zeros(0, dtype=bool)
    w = np.maximum(VERIFY_RTOL, 4.0 * rel) * roots
    below = np.maximum(brackets.lo, roots - w)
    above = np.minimum(brackets.hi, roots + w)
    post = brackets.post
    ev = counter(np.concatenate([below, above]), np.concatenate([post, post]))
    j = ev.j
    n = roots.size
    return (j[:n] != brackets.j_lo) | (j[n:] != brackets.j_lo + 1)


def _bisect_by_count(counter, brackets: Brackets) -> tuple[np.ndarray, np.ndarray]:
    """The root in each bracket (one count each) by bisection on J alone, to VERIFY_RTOL."""
    post, j_lo = brackets.post, brackets.j_lo
    lo, hi = brackets.lo.copy(), brackets.hi.copy()
    while True:
        todo = np.flatnonzero(hi - lo > VERIFY_RTOL * hi)
        if todo.size == 0:
            break
        mid = 0.5 * (lo[todo] + hi[todo])
        up = counter(mid, post[todo]).j > j_lo[todo]
        hi[todo] = np.where(up, mid, hi[todo])
        lo[todo] = np.where(up, lo[todo], mid)
    root = 0.5 * (lo + hi)
    return root, (hi - lo) / hi


def _refine_on_chain(counter, plan, ps, brackets: Brackets, rtol):
    """The ``brackets`` refined again on the link-by-link factorisation (where ``counter``
    refines on the assembled matrix), its work tallied in ``counter``; the roots and their
    accuracy, shape (r,) each."""
    chain = Counter(plan, ps, dense=False)
    out = _refine(chain, brackets, rtol)
    counter.batches += chain.batches
    counter.frequencies += chain.frequencies
    return out


def _verified(counter, plan, ps, brackets: Brackets, roots, rel, rtol):
    """The refined roots, those the count rejects refined again on the link-by-link
    factorisation (where the first refinement used the assembled matrix), and those it still
    rejects found by bisection on the count (slow, but J is exact)."""
    bad = np.flatnonzero(_misplaced(counter, brackets, roots, rel))
    if bad.size and counter.dense:
        r2, a2 = _refine_on_chain(counter, plan, ps, brackets.take(bad), rtol)
        roots, rel = roots.copy(), rel.copy()
        roots[bad], rel[bad] = r2, a2
        bad = bad[_misplaced(counter, brackets.take(bad), r2, a2)]
    if bad.size:
        roots, rel = roots.copy(), rel.copy()
        roots[bad], rel[bad] = _bisect_by_count(counter, brackets.take(bad))
    return roots, rel


def _root_free(points: Points, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each simple cell k (points k, k + 1), the evaluated points farthest below and
    above it between which J and the member counts change only across the cell: no other
    root and no member pole lies between them, shape (r,) each."""
    om, pp, jj, mm = points.omega, points.post, points.j, points.members
    same = (pp[1:] == pp[:-1]) & (jj[1:] == jj[:-1]) & np.all(mm[1:] == mm[:-1], axis=(1, 2))
    idx = np.arange(om.size)
    start = np.maximum.accumulate(np.where(np.r_[True, ~same], idx, 0))
    end = np.minimum.accumulate(np.where(np.r_[~same, True], idx, om.size - 1)[::-1])[::-1]
    return om[start[cells]], om[end[cells + 1]]


def _probe(counter, plan, brackets: Brackets, roots, below, above) -> np.ndarray:
    """The accuracy of refined roots measured around them (:mod:`analytic.probes`),
    relative, shape (r,).

    The sign test is the count, which must be ``j_lo`` at root (1 - d) and ``j_lo`` + 1 at
    root (1 + d), within (``below``, ``above``), the neighbourhood free of other roots and
    poles; f is the determinant of the refinement (every bending block bordered). Always on
    the link-by-link factorisation, the count's own: on short chains the assembled matrix's
    determinant may be the noisier one (its roots are then the count's, refined again on the
    chain by :func:`_verified`).
    """
    post, j_lo = brackets.post, brackets.j_lo
    room = np.minimum(roots - below, above - roots) / roots
    m = brackets.mask.copy()
    m[:, :, 1] = True

    def probe(index: np.ndarray, steps: np.ndarray):
        rows, cols, d, x_lo, x_hi = pairs(roots[index], room[index], steps)
        fails = np.zeros((index.size, steps.size), dtype=bool)
        dist = np.zeros((index.size, steps.size))
        if rows.size == 0:
            return fails, dist
        at = index[rows]
        k = rows.size
        ev = counter(
            np.concatenate([x_lo, x_hi]),
            np.concatenate([post[at], post[at]]),
            np.concatenate([m[at], m[at]]),
        )
        j, sgn, la = ev.j, ev.sign, ev.logabs
        fails[rows, cols] = (j[:k] != j_lo[at]) | (j[k:] != j_lo[at] + 1)
        with np.errstate(over="ignore", invalid="ignore"):
            ratio = sgn[k:] * sgn[:k] * np.exp(la[k:] - la[:k])
        dist[rows, cols] = secant_distance(
            roots[at], d, room[at], x_lo, x_hi, ratio, plan.breakpoints
        )
        return fails, dist

    return measured(roots.size, probe)


def _perturbed_inputs(ps: Postures, members: MemberEval, post, rng, on):
    """The link-by-link factorisation's inputs at m frequencies, the rows ``on`` (m,) each
    perturbed by its own (1 + eps u), u uniform in (-1, 1) from ``rng``: the members and a
    chain of m postures (one a row: joint cosines and sines, bodies, springs)."""
    eps = np.finfo(float).eps

    def scaled(a, axis=0):
        shape = [1] * a.ndim
        shape[axis] = on.size
        return a * (1.0 + eps * rng.uniform(-1.0, 1.0, size=a.shape) * on.reshape(shape))

    m = post.size
    mem = replace(
        members,
        local_rel=scaled(members.local_rel),
        d_bending_rel=scaled(members.d_bending_rel),
        f_bending_rel=scaled(members.f_bending_rel),
        kappa=scaled(members.kappa),
    )
    ch = ps.chain
    cos = ch.cos if ch.cos.ndim == 2 else ch.cos[:, None]
    sin = ch.sin if ch.sin.ndim == 2 else ch.sin[:, None]

    def spring(k):
        return None if k is None else scaled(np.full(m, float(k)))

    return mem, replace(
        ch,
        cos=scaled(cos[:, post], axis=1),
        sin=scaled(sin[:, post], axis=1),
        tip_mass=scaled(np.repeat(ch.tip_mass[:, None], m, axis=1), axis=1),
        tip_inertia=scaled(np.repeat(ch.tip_inertia[:, None], m, axis=1), axis=1),
        joint_k=tuple(spring(k) for k in ch.joint_k),
        shoulder_k=spring(ch.shoulder_k),
    )


def _f_values(plan, ps, omega, post, mask, rng, on):
    """Sign and log |f| of the chain's :func:`factor` at ``omega`` (m,) of postures ``post``,
    the inputs of the rows ``on`` perturbed (:func:`_perturbed_inputs`); each (m,)."""
    members = evaluate_members(plan.table, omega)
    mem, rows = _perturbed_inputs(ps, members, post, rng, on)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out = factor(rows, omega, mem, mask, posture=np.arange(omega.size))
    return out.sign, out.logabs


def _factorisation_error(
    plan: ChainPlan,
    ps: Postures,
    post: np.ndarray,
    roots: np.ndarray,
    mask: np.ndarray,
    gap: np.ndarray,
) -> np.ndarray:
    """The relative error that rounding in the evaluation and the link-by-link factorisation
    of f can put into each root, by perturbation: shape (r,).

    Formulation: docs/FORMULATION.md (R.7).

    The factorisation (:func:`analytic.dynamic_stiffness.chain.factor`, which also gives the
    count) is backward stable stage by stage: the computed f is the exact f of inputs each
    off by a few ulps. So f is evaluated at the root with every input (member matrices,
    bodies, springs, the joints' cosines and sines) perturbed by (1 + eps u), u uniform in
    (-1, 1), FACTOR_SAMPLES times, and each perturbation moves f's zero by
    delta = (f_u - f) / f' (f' from the central difference over SLOPE_STEPS). The error
    stated is FACTOR_GRADING times the root mean square of delta (inf where no step brackets
    the root alone). It covers what the probes around the root cannot see: an error of f
    smooth in omega, and a band of rounding that the count's sparse probes miss or that the
    bracket cuts off (on a 50 um hair between two steel tubes the count was noise over
    2.5e-11 of mode 23, the bracket from it ended below the true root, and the root 9.7e-12
    off was stated 2.9e-13). On the bundled arms it is 1e-15 to 5e-14.

    Parameters
    ----------
    post, roots : ndarray, shape (r,)
        Posture and root (rad/s) of each simple root.
    mask : ndarray of bool, shape (r, n, 2)
        The blocks bordered in f.
    gap : ndarray, shape (r,)
        Relative distance to the nearest other root.
    """
    r = roots.size
    shift = np.full(r, np.inf)
    if r == 0:
        return shift
    rng = default_rng(FACTOR_SEED)
    steps = SLOPE_STEPS
    plain = 1 + 2 * steps.size
    # per root: the root, then (1 -/+ h) for each step, then the perturbed roots
    rel = np.concatenate(
        [[0.0], np.ravel(np.stack([-steps, steps], axis=1)), np.zeros(FACTOR_SAMPLES)]
    )
    width = rel.size
    perturb = np.arange(width) >= plain
    per = width * frequency_bytes(plan.table.n, ps.g_hat.shape[-1], False)
    chunk = max(1, int(CHUNK_BYTES // per))
    jumps = plan.breakpoints
    for a in range(0, r, chunk):
        part = np.arange(a, min(a + chunk, r))
        q = part.size
        om = (roots[part, None] * (1.0 + rel[None, :])).reshape(-1)
        sg, la = _f_values(
            plan,
            ps,
            om,
            np.repeat(post[part], width),
            np.repeat(mask[part], width, axis=0),
            rng,
            np.tile(perturb, q),
        )
        sg, la = sg.reshape(q, width), la.reshape(q, width)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            f = sg * np.exp(la - la[:, 1:2])
            lo, hi = f[:, 1:plain:2], f[:, 2:plain:2]  # (q, steps)
            w_lo = roots[part, None] * (1.0 - steps[None, :])
            w_hi = roots[part, None] * (1.0 + steps[None, :])
            ok = (
                (lo * hi < 0)
                & (steps[None, :] <= gap[part, None] / 8.0)
                & (np.searchsorted(jumps, w_lo) == np.searchsorted(jumps, w_hi))
            )
            slope = ((hi - lo) / (2.0 * steps[None, :]))[np.arange(q), np.argmax(ok, axis=1)]
            # (at a root where a pivot is exactly singular f has no number: it is 0 there)
            f0 = np.where(np.isfinite(f[:, :1]), f[:, :1], 0.0)
            delta = (f[:, plain:] - f0) / slope[:, None]
            # (a perturbed sample may land a pivot exactly on a member's pole: no number)
            finite = np.isfinite(delta)
            used = finite.sum(axis=1)
            rms = np.sqrt(
                np.sum(np.where(finite, delta * delta, 0.0), axis=1) / np.maximum(used, 1)
            )
        valid = ok.any(axis=1) & (2 * used >= FACTOR_SAMPLES)
        shift[part] = np.where(valid & np.isfinite(rms), rms, np.inf)
    return FACTOR_GRADING * shift


def _bounded(counter, plan, ps, brackets: Brackets, roots, rel, measured, below, above, rtol):
    """The roots, their refinement's accuracy and the measured accuracy, the latter at least
    the link-by-link factorisation's error (:func:`_factorisation_error`).

    Roots refined on the assembled matrix (``counter.dense``) are probed on the chain: its
    secants around such a root measure how far the LU's zero lies from the chain's, which
    the chain's bound covers. Where the refinement's or the probes' accuracy exceeds
    FACTOR_SWITCH times the chain's bound (and FACTOR_SWITCH_FLOOR), the root is refined
    again on the chain and probed there, and that root kept where the count confirms it and
    it states the better accuracy: on the bundled three-link arm (inextensible, mode 9) the
    LU's root was 9.9e-14 off (stated 2.9e-13), the chain's is 2e-16 off (stated 4.5e-15).
    """
    post = brackets.post
    m = brackets.mask.copy()
    m[:, :, 1] = True
    gap = _gaps(post, roots)
    chain_err = _factorisation_error(plan, ps, post, roots, m, gap)
    if not counter.dense:
        return roots, rel, np.maximum(measured, chain_err)
    own = np.maximum(rel, measured)
    again = np.flatnonzero((own > FACTOR_SWITCH * chain_err) & (own > FACTOR_SWITCH_FLOOR))
    if again.size:
        r2, a2 = _refine_on_chain(counter, plan, ps, brackets.take(again), rtol)
        ok = ~_misplaced(counter, brackets.take(again), r2, a2)
        sel, r2, a2 = again[ok], r2[ok], a2[ok]
        p2 = _probe(counter, plan, brackets.take(sel), r2, below[sel], above[sel])
        c2 = _factorisation_error(plan, ps, post[sel], r2, m[sel], gap[sel])
        # kept where the chain's root states better than the assembled matrix's
        better = np.maximum.reduce([a2, p2, c2]) < np.maximum(own[sel], chain_err[sel])
        sel = sel[better]
        if sel.size:
            roots, rel, measured = roots.copy(), rel.copy(), measured.copy()
            roots[sel], rel[sel], measured[sel] = r2[better], a2[better], p2[better]
            chain_err[sel] = c2[better]
    return roots, rel, np.maximum(measured, chain_err)


def _gaps(post: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """The relative distance from each root to the nearest other one of its posture (roots
    sorted by posture, then omega), inf for a lone root; shape (r,)."""
    if roots.size == 0:
        return np.zeros(0)
    same = post[1:] == post[:-1]
    d = np.where(same, np.diff(roots), np.inf)
    return np.minimum(np.r_[np.inf, d], np.r_[d, np.inf]) / roots


def _multisection_step(ev, k_ms, ms, pts, sign_lo, lo, hi, x, err, mask, accuracy, n):
    """The multisection of the brackets ``ms``: the cell where det K changes sign, and the
    estimates of :func:`_estimate` from the samples around it (one posture per bracket)."""
    r = ms.size
    width = MULTISECT + 1
    sgn = ev.sign_k[:k_ms].reshape(r, width)
    near = ev.near[:k_ms]
    # the sign at lo is (-1)^s; the change happens after the last point with that sign
    same = sgn[:, 1:-1] == sign_lo[ms][:, None]
    k = same.sum(axis=1)  # interior points left of the root (monotone in exact arithmetic)
    rows = np.arange(r)
    flat = rows * width + k
    owner = np.repeat(rows, width)
    xs, e = _estimate(
        pts.reshape(-1),
        ev.sign[:k_ms],
        ev.logabs[:k_ms],
        near,
        np.zeros((k_ms, n, 2), dtype=int),
        owner,
        flat,
    )
    nr = near.reshape(r, width, n, 2)
    mask[ms] = mask[ms] | nr[rows, k] | nr[rows, k + 1]
    a, b = pts[rows, k], pts[rows, k + 1]
    lo[ms], hi[ms] = a, b
    x[ms] = xs
    err[ms] = e
    accuracy[ms] = (b - a) / b


# --------------------------------------------------------------------------------------------
# The whole search
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Roots:
    """The distinct natural frequencies above 0 found for P postures (flattened).

    Attributes
    ----------
    post : ndarray of int, shape (R,)
    omega : ndarray, shape (R,)
        rad/s, ascending within each posture.
    multiplicity : ndarray of int, shape (R,)
    accuracy : ndarray, shape (R,)
        Estimated relative accuracy: the largest of the refinement's own estimate, the one
        measured around the root (:func:`_probe`) and the factorisation's error
        (:func:`_factorisation_error`), or the width of a repeated root's bracket.
    flags : list of list of (member, kind)
        The member blocks whose clamped-clamped count changes across a degenerate bracket
        (a root on a member pole); empty for refined roots.
    batches, frequencies : int
        The work: count evaluations (batches) and trial frequencies.
    estimated : bool
        Whether the Ritz estimates placed the first counts.
    """

    post: np.ndarray
    omega: np.ndarray
    multiplicity: np.ndarray
    accuracy: np.ndarray
    flags: list
    batches: int
    frequencies: int
    estimated: bool


def find_roots(
    plan: ChainPlan, ps: Postures, wanted: int, rtol: float, dense: bool, *, probe: bool = True
) -> Roots:
    """Every natural frequency above 0 of each posture up to count ``wanted`` (rigid-body
    modes included in the count), bracketed by the count and refined to ``rtol``; with
    ``probe`` the accuracy of each root is also measured around it (:func:`_probe`) and
    bounded by perturbing the factorisation (:func:`_factorisation_error`).

    Raises
    ------
    flexmodes.errors.SolverError
        When a root cannot be bracketed or refined below FAIL_RTOL.
    """
    n = plan.table.n
    counter = Counter(plan, ps, dense)
    points = _origin(ps.count, n, plan.zero)
    estimated = False
    if wanted > plan.zero:
        cl = _clusters(plan, ps, wanted)
        if cl is not None:
            om, post = cl
            ev = counter(om, post)
            points = _merge(points, om, post, ev)
            estimated = True
        # whatever the estimates did not reach (or without them), the ladder
        last = np.r_[np.flatnonzero(np.diff(points.post)), points.post.size - 1]
        start = np.where(points.omega[last] > 0, 2.0 * points.omega[last], plan.w_ref / 64.0)
        points = _ladder(counter, points, wanted, start)
        points = _bracket(counter, points, wanted)
    om, pp, jj, mm = points.omega, points.post, points.j, points.members
    cell = (
        np.flatnonzero((pp[:-1] == pp[1:]) & (jj[1:] > jj[:-1]) & (jj[:-1] < wanted))
        if om.size > 1
        else np.zeros(0, dtype=int)
    )
    same = np.all(mm[cell] == mm[cell + 1], axis=(1, 2))
    simple = cell[((jj[cell + 1] - jj[cell]) == 1) & same]
    degenerate = np.setdiff1d(cell, simple)
    x, err = _estimate(om, points.sign, points.logabs, points.near, mm, pp, simple)
    brackets = Brackets(
        post=pp[simple],
        lo=om[simple],
        hi=om[simple + 1],
        j_lo=jj[simple],
        x=x,
        err=err,
        s_lo=jj[simple] - mm[simple].sum(axis=(1, 2)),
        mask=points.near[simple] | points.near[simple + 1],
    )
    roots, rel = _refine(counter, brackets, rtol)
    roots, rel = _verified(counter, plan, ps, brackets, roots, rel, rtol)
    measured = np.zeros(roots.size)
    if probe:
        below, above = _root_free(points, simple)
        measured = _probe(counter, plan, brackets, roots, below, above)
        roots, rel, measured = _bounded(
            counter, plan, ps, brackets, roots, rel, measured, below, above, rtol
        )
    limit = max(FAIL_RTOL, rtol)
    bad = ~(rel <= limit)
    if np.any(bad):
        first = int(brackets.j_lo[bad][0]) + 1
        raise SolverError(
            "analytic",
            f"the root in its bracket could not be refined below a relative {limit:g} "
            f"(estimated {float(rel[bad][0]):.1e})",
            mode=first,
        )
    d_om = 0.5 * (om[degenerate] + om[degenerate + 1])
    d_acc = (om[degenerate + 1] - om[degenerate]) / om[degenerate + 1]
    flags = [[] for _ in simple] + [
        [(int(i), int(kind)) for i, kind in np.argwhere(mm[k] != mm[k + 1])] for k in degenerate
    ]
    post_all = np.concatenate([pp[simple], pp[degenerate]])
    om_all = np.concatenate([roots, d_om])
    order = np.lexsort((om_all, post_all))
    return Roots(
        post=post_all[order],
        omega=om_all[order],
        multiplicity=np.concatenate(
            [np.ones(simple.size, dtype=int), (jj[degenerate + 1] - jj[degenerate])]
        )[order],
        accuracy=np.maximum(np.concatenate([np.maximum(rel, measured), d_acc]), plan.floor)[order],
        flags=[flags[i] for i in order],
        batches=counter.batches,
        frequencies=counter.frequencies,
        estimated=estimated,
    )


__all__ = [
    "ChainPlan",
    "Counter",
    "Postures",
    "Roots",
    "dense_determinant",
    "find_roots",
    "make_chain_plan",
    "make_postures",
]
