"""Every root of det M(omega), none twice, none spurious, and the null vectors.

The natural frequencies are the roots of the determinant of the characteristic matrix
(:mod:`analytic.paper`). They are found on a scan grid by complementary tests and refined to
machine precision:

1. *Nothing below a proven bound.* In the low-frequency basis det M is an entire function of
   lambda = omega^2 of order < 1 whose zeros are exactly the eigenvalues lambda_j >= 0, so
   det M(lambda) = C lambda^p prod (1 - lambda / lambda_j) (p pins). The slope of
   log(det M / lambda^p) at 0 is -sum 1 / lambda_j, so lambda_1 >= 1 / sum 1 / lambda_j; the
   secant slope over a short step overestimates the sum (every higher power sum is positive),
   which keeps the bound on the safe side. The scan starts just below it.
2. *A grid as fine as the root density.* Below omega the structure has J0(omega) + s{K} roots
   (Wittrick-Williams), J0 the member clamped-clamped frequencies and 0 <= s{K} <= the number
   of joint degrees of freedom; J0 grows like the phases of the member waves, G(omega) =
   sum_i L_i (k_axial + k_bending + k_second-spectrum) / pi. The grid is uniform in
   R G(omega) + R_log ln(omega): about R cells per expected root, and relative steps of at most
   1 / R_log where lumped bodies and springs rather than waves set the roots. Each link's
   regime breakpoints (:func:`analytic.member.wavenumbers.regime_breakpoints`) are grid points,
   evaluated in the basis of either side; signs are never compared across them.
3. *Two tests per cell.* The matrix is used with columns of comparable size and rows scaled to
   unit norm (positive factors: the determinant keeps its sign and continuity).

   - A sign change of det between neighbouring grid points brackets an odd number of roots.
   - The local linear model M_j + delta M'_j at every grid point (M' from its neighbours)
     predicts the roots near it, as the eigenvalues of a pencil: invariant to scaling, blind
     to merely small singular values, and it sees two roots where two near-null directions
     fall together, with or without a sign change (a close pair, a double root). A cell whose
     predicted roots outnumber its sign changes is zoomed: re-sampled eight times finer and
     tested again, until the extra sign changes show, or the finer models predict no more,
     or the window is narrower than 1e-12 relative, where the roots are reported together
     with the multiplicity the models give.
   - Where every joint angle is a multiple of 180 degrees the axial and bending equations
     decouple exactly; they are then two separate determinants, so that coincident axial and
     bending frequencies come out as a double root with one vector of each kind.

   Brackets are refined all at once with Chandrupatla's method
   (:func:`scipy.optimize.elementwise.find_root`), to a few ulps.

The scan is extended until enough roots are found, and only the brackets that can hold one of
the requested roots are refined. Mode vectors are the right singular vectors of the smallest
singular values of the scaled matrix at each root (both of a double root); the rigid-body
modes' come from the mechanism's kinematics (:func:`analytic.paper.matrix.rigid_body_coefficients`),
so that an elastic mode far below the links' own frequencies, which makes M(0) nearly singular
in one more direction, needs no separating from them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import elementwise

from analytic.member.wavenumbers import wavenumbers
from analytic.paper.matrix import (
    Plan,
    characteristic_from_states,
    link_end_states,
    rigid_body_coefficients,
    term_weights,
)
from analytic.probes import measured, pairs, secant_distance
from analytic.shapes import ExactModes
from flexmodes.errors import SolverError

#: Grid cells per unit of the member-phase count G (about one root per unit).
CELLS_PER_ROOT = 6.0
#: Grid cells per e-fold of frequency: steps of at most 1/12 (8 %) where lumped bodies and
#: joint springs rather than member waves set the roots.
CELLS_PER_EFOLD = 12.0
#: A grid point closer to a regime breakpoint than this fraction of its cell is dropped, so
#: that the cells beside a breakpoint are not slivers (whose one-sided tests see only noise).
BREAKPOINT_GAP = 0.3
#: Predicted roots (of the local linear models) at most this many cells off the real axis
#: count: det M has real zeros only, so an imaginary part is the model's error. A close pair
#: is sensitive: a model error e (in cells) can turn it into a complex pair about sqrt(e) off
#: the axis, and e is ~1e-3 at about six cells per root.
IMAG_REACH = 0.5
#: Sub-cells per grid cell in a zoom round of a suspect window.
ZOOM_CELLS = 8
#: Zoom rounds before giving up (a window narrows about eightfold a round: from 10 % to
#: 1e-12 takes about 12).
ZOOM_ROUNDS = 40
#: A zoom window narrower than this (relative) that still predicts more roots than it has
#: sign changes holds roots closer than this: a double root (or roots closer than 1e-12,
#: reported as one multiple root).
CLUSTER_RTOL = 1e-12
#: Half-width, in cells, of the bracket placed around a predicted root before refinement.
TIGHT_BRACKET = 4e-3
#: Roots from the two bases of one breakpoint closer than this (relative) are one root.
MERGE_RTOL = 1e-10
#: Residual ||M c|| / (||M|| ||c||) above which a mode is refused (refined modes reach ~1e-15).
RESIDUAL_LIMIT = 1e-7
#: With a refinement tolerance rtol the residual of a null vector can reach about
#: |omega dM/domega| / |M| times rtol (up to about 1e3 on these matrices): the limit is then
#: this times rtol where that exceeds RESIDUAL_LIMIT.
RESIDUAL_PER_RTOL = 1e4
#: The lower bound's secant step may reach this fraction of the bound it gives where its
#: rounding does not allow the usual 1e-3: log(1 - lambda / lambda_j) is concave, so a secant
#: anywhere below the lowest root overestimates the slope at 0 and the bound stays a bound;
#: a step this far below it leaves no room for a root beneath the step.
MAX_STEP_RATIO = 0.25
#: Steps of the lower bound's search before it gives up.
BOUND_STEPS = 200
#: The lower bound's two secant slopes (over lambda in step [c0, 1/10] and [1/10, 1]) must
#: agree to this (relative) to show that rounding is far below the rise; their true
#: difference is of order step / lambda_1 <= 1e-2 at the accepted steps.
SLOPE_RTOL = 0.05
#: The brackets are refined to this fraction of the rtol asked (never below 4 ulps): the
#: probes around a root (:func:`_accuracy`) measure the secant's distance from the refined
#: root, so a root refined only to rtol itself states up to PROBE_SCATTER (3) times its own
#: bracket error, which put simple cantilevers at 1.2-1.8e-12 for rtol 1e-12 (an
#: AccuracyWarning on a well-conditioned arm). Chandrupatla's iteration converges
#: superlinearly: the three decades cost about one evaluation more a root.
REFINE_MARGIN = 1e-3
#: Relative step of the central difference of the matrix at a root for the elimination's
#: error bound (:func:`_elimination_error`), at most an eighth of the distance to the nearest
#: other root: its truncation (h^2 relative) and rounding (eps / h of the entries' size
#: against their change) are both far below the bound's own factor-of-ten slack.
DIFF_STEP = 1e-6
#: Extensions of the scan before giving up.
MAX_EXTENSIONS = 60


@dataclass
class _Stats:
    evaluations: int = 0
    grid_points: int = 0
    windows: int = 0
    zoom_rounds: int = 0
    notes: list = field(default_factory=list)


@dataclass(frozen=True)
class _System:
    """A square subsystem of the characteristic matrix: its rows, columns and pin count."""

    rows: np.ndarray
    cols: np.ndarray
    pins: int
    name: str
    #: det is reported over 2^scale (:func:`_signed_det`): a constant of the solve, so that
    #: signs, ratios and the refinement are unchanged, and the determinants of a long chain
    #: (log det about -1000 for 200 links) neither underflow to 0 nor overflow.
    scale: int = 0


def _systems(plan: Plan, decouple: bool = True) -> list[_System]:
    """The determinants to search: the whole matrix, or its axial and bending parts."""
    everything = np.arange(plan.size)
    if not (plan.decoupled and decouple):
        return [_System(everything, everything, plan.n_pins, "coupled")]
    ar, ac = plan.axial_rows_cols()
    br = np.setdiff1d(everything, ar)
    bc = np.setdiff1d(everything, ac)
    bending = _System(br, bc, plan.n_pins, "bending")
    if all(m.axially_rigid for m in plan.members):
        # an inextensible collinear chain has no axial motion at all (U_1(0) = 0 carries along
        # the chain), so its axial determinant never vanishes: nothing to search there
        return [bending]
    # pins release rotations: only the bending equations become singular at omega = 0
    return [_System(ar, ac, 0, "axial"), bending]


# ---------------------------------------------------------------------------------------------
# Evaluation
# ---------------------------------------------------------------------------------------------


def _raw(
    plan: Plan, omega: np.ndarray, interval: np.ndarray, stats: _Stats
) -> tuple[np.ndarray, np.ndarray]:
    """The characteristic matrix with columns of comparable size, and the column sizes.

    Column b is divided by the size of its basis function: the root sum of squares of every
    term it contributes to the rows before cancellation (:func:`analytic.paper.matrix.term_weights`,
    so that the inertia of a heavy body counts) and of its reference-scaled end states. That
    size never vanishes, even where the column itself does (a basis function that meets every
    condition it enters, such as the second axial function of a single link at an axial
    natural frequency); scaling by the column's own norm would turn such a root into a sign
    jump.

    Returns
    -------
    mc : ndarray, shape (m, 6 n, 6 n)
        M with column b divided by ``size[:, b]``.
    size : ndarray, shape (m, 6 n)
    """
    stats.evaluations += int(omega.size)
    states = link_end_states(plan, omega, interval)
    weights = term_weights(plan, omega)
    size = np.concatenate(
        [
            np.sqrt(
                np.einsum(
                    "mes,mesb->mb",
                    weights[:, i] + 1.0 / mem.state_scales[None, None, :] ** 2,
                    st**2,
                )
            )
            for i, (st, mem) in enumerate(zip(states, plan.members, strict=True))
        ],
        axis=1,
    )
    return characteristic_from_states(plan, omega, states) / size[:, None, :], size


def _equilibrate(mc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the column-sized matrix scaled to unit 2-norm.

    A row never vanishes (the basis is a fundamental system, so no condition is met by every
    basis function at once), so the factors are positive and continuous. Columns keep the
    size of their end states (:func:`_raw`): scaling them by their own norms would blow a
    column that vanishes at a root up into a sign jump, or (floored) into a root so narrow
    that no grid point sees the singular values fall. Returns the matrix and unit column
    factors (kept for the null vectors).
    """
    m1 = mc / _row_norms(mc)[..., :, None]
    return m1, np.ones(m1.shape[:-2] + m1.shape[-1:])


def _row_norms(m: np.ndarray) -> np.ndarray:
    rn = np.linalg.norm(m, axis=-1)
    return np.where(rn > 0, rn, 1.0)


def _sub(m: np.ndarray, system: _System) -> np.ndarray:
    d = m.shape[-1]
    if system.rows.size == d and system.cols.size == d:
        return m  # the whole matrix (rows and columns are arange(d)): no copy
    return m[:, system.rows[:, None], system.cols[None, :]]


def _signed_det(me: np.ndarray, scale: int = 0) -> np.ndarray:
    """det of each matrix of ``me`` (shape (m, d, d)) over 2^scale: by the banded LU for
    long chains, from the log of |det| (which never underflows), shape (m,)."""
    sign, logdet = _slogdet(me)
    with np.errstate(under="ignore", over="ignore"):
        if abs(scale) <= SAFE_SCALE:
            # a power of two: exact, so that the values are those of det itself, scaled
            return np.ldexp(sign * np.exp(logdet), -scale)
        return sign * np.exp(logdet - scale * math.log(2.0))


#: |scale| up to which det is formed first and then scaled by the exact power of two (no
#: underflow: |log det| stays below about 700 wherever the scale is this small).
SAFE_SCALE = 64


def _slogdet(me: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sign, log |det|) of each matrix of ``me``; the banded LU for long chains."""
    if me.shape[-1] >= BANDED_ORDER:
        band = _bandwidths(me)
        if 2 * band[0] + band[1] + 1 <= me.shape[-1] // 4:
            return _banded_slogdet(me, *band)
    return np.linalg.slogdet(me)


def _log_scale(plan: Plan, system: _System, omega: float, stats: _Stats) -> int:
    """The exponent that brings det of ``system`` at ``omega`` near 1 (0 if it is 0)."""
    mc, _ = _raw(plan, np.array([omega]), plan.interval_of(np.array([omega])), stats)
    _, logdet = _slogdet(_equilibrate(_sub(mc, system))[0])
    if not np.isfinite(logdet[0]):
        return 0
    return round(float(logdet[0]) / math.log(2.0))


#: Matrices of at least this order have their determinants from LAPACK's banded LU
#: (``dgbtrf``): the characteristic matrix is block bidiagonal (a joint's rows reach the
#: links on either side only), 6 sub- and super-diagonals whatever the number of links, so
#: the factorisation costs O(d) instead of O(d^3): 0.6 s for three 600 x 600 matrices (100
#: links) dense, 5 ms banded, the same sign and log |det| to the digits printed. Partial
#: pivoting picks the same pivots either way (nothing outside the band can be one). Below
#: it, numpy's batched dense LU is as fast and needs no loop over the matrices.
BANDED_ORDER = 96


def _bandwidths(me: np.ndarray) -> tuple[int, int]:
    """Sub- and super-diagonals (kl, ku) holding every non-zero of the matrices ``me``."""
    i, j = np.nonzero(np.any(me != 0.0, axis=0))
    if i.size == 0:
        return 0, 0
    return int(max(0, np.max(i - j))), int(max(0, np.max(j - i)))


@functools.lru_cache(maxsize=8)
def _band_indices(d: int, kl: int, ku: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns (i, j) of the entries of a d x d matrix within kl sub- and ku
    super-diagonals (the same for every matrix of a solve: computed once)."""
    offset = np.subtract.outer(np.arange(d), np.arange(d))  # i - j
    i, j = np.nonzero((offset <= kl) & (offset >= -ku))
    return i, j


def _banded_slogdet(me: np.ndarray, kl: int, ku: int) -> tuple[np.ndarray, np.ndarray]:
    """(sign, log |det|) of each matrix of ``me`` (shape (m, d, d), zero outside kl sub-
    and ku super-diagonals) from LAPACK's banded LU with partial pivoting, each (m,)."""
    from analytic.linalg import lapack

    gbtrf = lapack().dgbtrf
    m, d = me.shape[0], me.shape[-1]
    i, j = _band_indices(d, kl, ku)
    sign, logdet = np.zeros(m), np.full(m, -np.inf)
    unmoved = np.arange(d)
    for k in range(m):
        ab = np.zeros((2 * kl + ku + 1, d))
        ab[kl + ku + i - j, j] = me[k, i, j]
        lu, piv, info = gbtrf(ab, kl, ku, overwrite_ab=1)
        if info > 0:
            continue  # an exactly zero pivot: det is 0
        diag = lu[kl + ku]
        sign[k] = np.prod(np.sign(diag)) * (-1.0) ** np.count_nonzero(piv != unmoved)
        logdet[k] = np.sum(np.log(np.abs(diag)))
    return sign, logdet


#: Characteristic matrices of at most about this many bytes, with their work copies, are held
#: at once: the scan, its zoom, the refinement and the null vectors go through their
#: frequencies in chunks (:func:`_chunk`), so that memory grows linearly with the number of
#: modes and stays a bounded multiple of one matrix (6 n x 6 n: 11.5 MB for 200 links).
CHUNK_BYTES = 128 * 2**20

#: Work copies of one characteristic matrix in an evaluation (the assembly, its column and
#: row scalings, the subsystem, LU or eigenvalue workspace, the local linear model).
MATRIX_COPIES = 10


def sample_bytes(n: int) -> int:
    """Bytes of work arrays per frequency of an n-link characteristic matrix."""
    d = 6 * n
    return 8 * MATRIX_COPIES * d * d + 4096 * n


def memory_bytes(n: int, modes: int) -> int:
    """Estimated peak bytes of the paper method's root search and null vectors for ``modes``
    of an n-link arm (shapes not included, see :func:`analytic.shapes.memory_bytes`): a chunk
    of characteristic matrices (CHUNK_BYTES, or one matrix with its copies where that is
    more), the scan's grid (about 8 nodes a mode and 400 more, each with its predicted
    roots, 6 n complex, for up to two subsystems) and the lower bound's three matrices and
    their SVD."""
    d = 6 * n
    chunk = max(CHUNK_BYTES, sample_bytes(n))
    grid = (8 * modes + 400) * 2 * (16 * d + 64)
    bound = 3 * 12 * 8 * d * d
    return int(chunk + grid + bound + 64 * d * modes)


def _chunk(plan: Plan) -> int:
    """Frequencies evaluated at once."""
    return max(1, int(CHUNK_BYTES // sample_bytes(plan.n)))


@dataclass
class _Samples:
    """The characteristic matrix at a run of frequencies, for the tests of one subsystem.

    Attributes
    ----------
    omega, interval : ndarray, shape (m,)
    det : ndarray, shape (m,)
        Determinant of the row-normalised, column-sized subsystem matrix (its sign is that of
        det M).
    pred : ndarray, shape (m, d), complex
        The roots the local linear model of each node predicts (:func:`_predict`).
    mc, size : ndarray, shape (t, d, d) and (t, d)
        The column-sized subsystem matrix (:func:`_raw`) and its column sizes at the last
        t <= 2 nodes only: the next extension's first predictions need them.
    """

    omega: np.ndarray
    interval: np.ndarray
    det: np.ndarray
    pred: np.ndarray
    mc: np.ndarray
    size: np.ndarray

    def extend(self, other: _Samples) -> _Samples:
        """These samples followed by ``other`` (whose ``pred`` of this run's last node, if it
        has one more row than its own nodes, replaces this run's)."""
        extra = other.pred.shape[0] - other.omega.size
        pred = self.pred if extra == 0 else self.pred[:-extra]
        return _Samples(
            np.concatenate([self.omega, other.omega]),
            np.concatenate([self.interval, other.interval]),
            np.concatenate([self.det, other.det]),
            np.concatenate([pred, other.pred]),
            other.mc,
            other.size,
        )

    def tail(self, start: int) -> _Samples:
        return _Samples(
            self.omega[start:],
            self.interval[start:],
            self.det[start:],
            self.pred[start:],
            self.mc,
            self.size,
        )


def _dets(plan, systems, omega, interval, stats) -> list[np.ndarray]:
    """det of every subsystem's equilibrated matrix at the given frequencies (in chunks)."""
    out = [np.zeros(omega.size) for _ in systems]
    step = _chunk(plan)
    for a in range(0, omega.size, step):
        part = slice(a, a + step)
        mc, _ = _raw(plan, omega[part], interval[part], stats)
        for si, system in enumerate(systems):
            out[si][part] = _signed_det(_equilibrate(_sub(mc, system))[0], system.scale)
    return out


def _sample(plan, systems, omega, interval, stats, previous=None) -> list[_Samples]:
    """:class:`_Samples` of every subsystem at the given frequencies, in chunks.

    ``previous`` (one per subsystem) are the samples these continue: their last nodes are
    the new first node's left neighbours, and the prediction of their last node is redone
    with its new right neighbour (returned as one extra leading row of ``pred``).
    """
    k = omega.size
    step = _chunk(plan)
    d_of = [system.cols.size for system in systems]
    det = [np.zeros(k) for _ in systems]
    pred = [np.full((k, d), np.nan + 0j) for d in d_of]
    redo = [None] * len(systems)
    # the nodes before the current chunk that its predictions need: (omega, interval, mc,
    # size) of up to two
    ctx = []
    for si in range(len(systems)):
        if previous is None or previous[si].omega.size == 0:
            ctx.append(None)
        else:
            prev = previous[si]
            t = prev.mc.shape[0]
            ctx.append((prev.omega[-t:], prev.interval[-t:], prev.mc, prev.size))
    for a in range(0, k, step):
        b = min(a + step, k)
        hi = min(b + 1, k)  # the next node, the last one's right neighbour
        mc, size = _raw(plan, omega[a:hi], interval[a:hi], stats)
        for si, system in enumerate(systems):
            sub = _sub(mc, system)
            sz = size[:, system.cols]
            det[si][a:b] = _signed_det(_equilibrate(sub[: b - a])[0], system.scale)
            c = 0 if ctx[si] is None else ctx[si][0].size
            if c:
                bw = np.concatenate([ctx[si][0], omega[a:hi]])
                bi = np.concatenate([ctx[si][1], interval[a:hi]])
                bm = np.concatenate([ctx[si][2], sub])
                bs = np.concatenate([ctx[si][3], sz])
            else:
                bw, bi, bm, bs = omega[a:hi], interval[a:hi], sub, sz
            p = _predict(bw, bi, bm, bs)
            pred[si][a:b] = p[c : c + b - a]
            if a == 0 and c >= 2:
                redo[si] = p[c - 1]
            keep = slice(max(0, b - a - 2), b - a)
            ctx[si] = (omega[a:b][keep], interval[a:b][keep], sub[keep], sz[keep])
    out = []
    for si in range(len(systems)):
        rows = pred[si] if redo[si] is None else np.concatenate([redo[si][None], pred[si]])
        d = d_of[si]
        mc_t, sz_t = (np.zeros((0, d, d)), np.zeros((0, d))) if ctx[si] is None else ctx[si][2:]
        out.append(_Samples(omega, interval, det[si], rows, mc_t, sz_t))
    return out


# ---------------------------------------------------------------------------------------------
# Grid
# ---------------------------------------------------------------------------------------------


def _phase_count(plan: Plan, omega: np.ndarray) -> np.ndarray:
    """G(omega) = sum over links of L (k_axial + k_bending + k_second) / pi, shape (m,).

    Formulation: docs/FORMULATION.md (P.4).
    """
    omega = np.asarray(omega, dtype=float)
    total = np.zeros(omega.shape)
    for d, mem in enumerate(plan.distinct):
        wn = wavenumbers(mem, omega)
        k = np.sqrt(np.abs(wn.mu_minus)) + np.sqrt(np.maximum(-wn.mu_plus, 0.0))
        if not mem.axially_rigid:
            k = k + omega / mem.wave_speed
        total += plan.which.count(d) * mem.L * k / math.pi
    return total


def _resolution(plan: Plan, omega: np.ndarray, r: float, r_log: float) -> np.ndarray:
    return r * _phase_count(plan, omega) + r_log * np.log(omega)


def _grid(plan: Plan, w_lo: float, g_hi: float, r: float, r_log: float) -> np.ndarray:
    """Points from w_lo to where the phase count reaches g_hi, uniform in the resolution.

    Formulation: docs/FORMULATION.md (P.4).
    """
    span = w_lo * np.geomspace(1.0, 1e3, 64)
    while True:
        g = _phase_count(plan, span)
        if g[-1] >= g_hi:
            w_hi = float(span[np.argmax(g >= g_hi)])
            break
        span = span[-1] * np.geomspace(1.0, 1e3, 64)
    h_lo, h_hi = _resolution(plan, np.array([w_lo, w_hi]), r, r_log)
    aux = np.geomspace(w_lo, w_hi, int(min(2e5, 16 * (h_hi - h_lo) + 64)))
    h_aux = np.maximum.accumulate(_resolution(plan, aux, r, r_log))
    levels = h_lo + np.arange(0.0, h_hi - h_lo, 1.0)
    pts = np.interp(levels, h_aux, aux)
    pts[0] = w_lo
    return np.unique(np.append(pts, w_hi))


def _nodes(plan: Plan, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid points and regime intervals, each breakpoint inside twice (one per side's basis)."""
    bps = plan.breakpoints[(plan.breakpoints > pts[0]) & (plan.breakpoints < pts[-1])]
    if bps.size:
        idx = np.searchsorted(pts, bps)
        spacing = pts[idx] - pts[idx - 1]
        drop = np.zeros(pts.size, dtype=bool)
        drop[idx - 1] = bps - pts[idx - 1] < BREAKPOINT_GAP * spacing
        drop[idx] |= pts[idx] - bps < BREAKPOINT_GAP * spacing
        drop[[0, -1]] = False
        pts = pts[~drop]
    w = np.union1d(pts, bps)
    iv = plan.interval_of(w)
    at_bp = np.isin(w, bps)
    reps = np.where(at_bp, 2, 1)
    w2 = np.repeat(w, reps)
    iv2 = np.repeat(iv, reps)
    # the second copy of a breakpoint opens the interval above it
    starts = np.cumsum(reps) - reps
    iv2[starts[at_bp] + 1] += 1
    return w2, iv2


# ---------------------------------------------------------------------------------------------
# The lower bound
# ---------------------------------------------------------------------------------------------


def _lowest_root_bound(plan: Plan, system: _System, stats: _Stats) -> float:
    """A lower bound on the lowest non-zero root of the subsystem, rad/s.

    Formulation: docs/FORMULATION.md (P.3).

    g(lambda) = log |det M / lambda^p| = const + sum_j log(1 - lambda / lambda_j) is concave
    below the lowest root, so the secant slope over any interval there is steeper than
    g'(0) = -sum_j 1 / lambda_j, and |slope|^-1 <= lambda_1. The slope is taken at three
    points, lambda = step (c0, 1/10, 1) (c0 = 0, or 1/20 with pins), whose two secants must
    agree (to SLOPE_RTOL: their true difference is of order step / lambda_1): a check that
    the rounding of log |det| is far below the rise, which the worst-case bound N eps cond(M)
    asserts only for well-scaled matrices (a link 1e-7 of the others' length makes cond(M)
    1e13 at every frequency, yet log |det| is accurate to 1e-12 of its rise).
    """
    lam_ref = min(m.EI / (m.rhoS * m.L**4) for m in plan.members)
    step = 1e-8 * lam_ref
    # the secant's truncation bias, ~ step / lambda_1, is on the safe side (the slope's
    # magnitude grows with lambda); its rounding is not, and grows like cond(M) / step (cond
    # itself ~ 1 / step per pin, whose near-null pivots are ~ step): a longer step, with the
    # rounding added to the slope's magnitude
    target = 1e-3
    eps = np.finfo(float).eps
    frac = np.array([1.0 / 20.0 if system.pins else 0.0, 0.1, 1.0])
    raised = False  # the step was lengthened for the rounding: it cannot be much shorter
    # (enough iterations to walk the step down by 1e-3 from the links' own frequencies to a
    # first root 1e-300 below them: a joint spring of 1e-300 of the arm's scale)
    for _ in range(BOUND_STEPS):
        lam = step * frac
        w = np.sqrt(lam)
        mc, size = _raw(plan, w, plan.interval_of(w), stats)
        # one fixed (frequency-independent) scaling keeps log det's slope exact
        scaled = _sub(mc * (size / size[-1:])[:, None, :], system)
        scaled = scaled / np.linalg.norm(scaled[-1], axis=-1)[None, :, None]
        sign, logdet = np.linalg.slogdet(scaled)
        if np.any(sign != sign[-1]) or sign[-1] == 0:
            step *= 1e-3  # a root below the step: look closer to 0
            continue
        g = logdet.copy()
        if system.pins:
            g[1:] -= system.pins * np.log(lam[1:])
            g[0] -= system.pins * math.log(lam[0])
        slopes = np.diff(g) / np.diff(lam)
        rise = g[-1] - g[1]
        # log |det| moves by at most sum_i |d sigma_i| / sigma_i <= N cond eps at each point
        cond = np.linalg.cond(scaled[1:])
        worst = float(np.sum(np.minimum(cond, 1.0 / eps))) * scaled.shape[-1] * eps
        agree = abs(slopes[1] - slopes[0]) <= SLOPE_RTOL * abs(slopes[1])
        rounding = worst if worst <= 0.1 * -rise or not agree else 0.0
        steep = max(-slopes[0], -slopes[1])
        if not agree and rise < 0 and slopes[0] < 0 and step * steep > SLOPE_RTOL:
            # the secants disagree by their truncation (step / lambda_1 ~ step * slope is
            # not small), not by rounding: a root close above the step (several soft modes
            # beside a pin's); look closer to 0
            step = target / steep
            raised = False
            continue
        if rise >= 0 or slopes[0] >= 0 or rounding > 0.1 * -rise:
            # |det| cannot grow for a real-rooted product, or it falls by less than its
            # rounding: the step is too short
            step *= 10.0
            raised = True
            continue
        slope = max(-slopes[0], -slopes[1]) + rounding / (lam[-1] - lam[1])
        bound = 1.0 / slope
        ratio = step / bound
        # the target ratio, or (where the rounding keeps the step long: a first root far
        # below the links' own frequencies, several pins) any step well below the bound: the
        # secant then overestimates the slope more, which only lowers the bound
        if 0.1 * target <= ratio <= 10.0 * target or (raised and ratio <= MAX_STEP_RATIO):
            return math.sqrt(bound)
        step = target * bound
        raised = False
    raise SolverError("analytic", "no lower bound on the lowest natural frequency was found")


# ---------------------------------------------------------------------------------------------
# Suspect windows and their zoom
# ---------------------------------------------------------------------------------------------


def _predict(w, iv, mc, size) -> np.ndarray:
    """Roots predicted near each sample by the local linear model of the matrix.

    Formulation: docs/FORMULATION.md (P.5).

    At node j, M(omega_j + delta) ~ M_j + delta M'_j, with M'_j the (second-order, on uneven
    spacing) central difference of the neighbouring samples in the same regime interval
    (one-sided at an interval's ends), all in node j's scaling. The model's roots are the
    delta where M_j + delta M'_j is singular, delta = -1/mu for the eigenvalues mu of
    M_j^-1 M'_j. They are invariant to row and column scaling, so a singular value that is
    merely small (a stiff or soft direction) does not predict a root, while two near-null
    directions falling together (a close pair, a double root) predict two, even when the
    determinant does not change sign. det M has real zeros only, so complex predictions are
    model error: those close to the real axis are kept as roots at their real part.

    Returns
    -------
    ndarray, shape (m, d), complex
        omega_j + delta (NaN where no model can be formed).
    """
    k, d = mc.shape[:2]
    out = np.full((k, d), np.nan + 0j)
    if k < 2:
        return out
    left = np.zeros(k, dtype=bool)
    left[1:] = (iv[1:] == iv[:-1]) & (w[1:] > w[:-1])
    right = np.zeros(k, dtype=bool)
    right[:-1] = left[1:]
    use = left | right
    j = np.flatnonzero(use)
    jl = np.where(left[j], j - 1, j)
    jr = np.where(right[j], j + 1, j)
    h1 = w[j] - w[jl]
    h2 = w[jr] - w[j]
    # weights of the three-point derivative (two-point where a side is missing)
    both = (h1 > 0) & (h2 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cl = np.where(both, -h2 / (h1 * (h1 + h2)), np.where(h1 > 0, -1.0 / h1, 0.0))
        cr = np.where(both, h1 / (h2 * (h1 + h2)), np.where(h2 > 0, 1.0 / h2, 0.0))
    cm = -(cl + cr)
    raw = mc * size[:, None, :]  # M itself, column by column
    scale = 1.0 / size[j]  # node j's column sizes
    deriv = (
        cl[:, None, None] * raw[jl] + cm[:, None, None] * raw[j] + cr[:, None, None] * raw[jr]
    ) * scale[:, None, :]
    base = mc[j]
    rn = _row_norms(base)[:, :, None]
    a, b = base / rn, deriv / rn
    band = _bandwidths(a) if d >= BANDED_ORDER else (d, d)
    if 2 * band[0] + band[1] + 1 <= d // 4:
        # a long chain: only the roots within reach of a node are of use (_excess reads
        # those within half a cell), the few largest |mu|, from the banded LU
        reach = np.maximum(h1, h2)
        mu = np.stack([_banded_pencil(a[r], b[r], reach[r], *band) for r in range(j.size)])
        with np.errstate(divide="ignore", invalid="ignore"):
            out[j] = w[j][:, None] - 1.0 / mu
        return out
    try:
        mu = np.linalg.eigvals(np.linalg.solve(a, b))
    except np.linalg.LinAlgError:
        # an exactly singular node is itself a root (mu = inf predicts it there)
        mu = np.full((j.size, d), np.inf + 0j)
        for n_ in range(j.size):
            try:
                mu[n_] = np.linalg.eigvals(np.linalg.solve(a[n_], b[n_]))
            except np.linalg.LinAlgError:
                continue
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = -1.0 / mu
    out[j] = w[j][:, None] + delta
    return out


def _banded_pencil(a: np.ndarray, b: np.ndarray, reach: float, kl: int, ku: int) -> np.ndarray:
    """The eigenvalues mu of a^-1 b with |1 / mu| <= ``reach`` (NaN for the rest), shape (d,).

    ``a`` is zero outside kl sub- and ku super-diagonals (the characteristic matrix of a long
    chain): ARPACK's implicitly restarted Arnoldi iteration on x -> a^-1 (b x), with a's
    banded LU, finds the largest |mu| a few at a time (6, then twice as many while the
    smallest found is still within reach) in O(d) work per product instead of the dense
    eigenvalues' O(d^3): on a 30-link chain the same predictions to every digit printed,
    0.03 s instead of 4.9 s for ten nodes. Where it does not converge, the dense eigenvalues
    are taken. An exactly singular ``a`` gives mu = inf (the node is a root).
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    from analytic.linalg import lapack

    d = a.shape[0]
    out = np.full(d, np.nan + 0j)
    i, j = _band_indices(d, kl, ku)
    ab = np.zeros((2 * kl + ku + 1, d))
    ab[kl + ku + i - j, j] = a[i, j]
    lu, piv, info = lapack().dgbtrf(ab, kl, ku)
    if info > 0:
        out[0] = np.inf
        return out
    gbtrs = lapack().dgbtrs
    # b has a's band (both are combinations of the characteristic matrix): b x by diagonals
    bb = np.zeros((kl + ku + 1, d))
    bb[ku + i - j, j] = b[i, j]

    def apply(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float).ravel()
        y = np.zeros(d)
        for k in range(-ku, kl + 1):  # the diagonal i - j = k
            lo, hi = max(0, -k), min(d, d - k)  # columns j of that diagonal
            y[lo + k : hi + k] += bb[ku + k, lo:hi] * x[lo:hi]
        return gbtrs(lu, kl, ku, y, piv)[0]

    op = LinearOperator((d, d), matvec=apply, dtype=float)
    k = ARNOLDI_FIRST
    while True:
        try:
            mu = eigs(op, k=k, which="LM", v0=np.ones(d), return_eigenvectors=False)
        except ArpackNoConvergence:
            mu = np.linalg.eigvals(np.linalg.solve(a, b))
            break
        if np.min(np.abs(mu)) * reach < 1.0 or k >= d - 2:
            break
        k = min(2 * k, d - 2)
    mu = mu[np.abs(mu) * reach >= 1.0]
    out[: mu.size] = mu
    return out


#: Eigenvalues of the first Arnoldi call of :func:`_banded_pencil` (about six grid cells per
#: root put one or two within reach of a node).
ARNOLDI_FIRST = 6


def _excess(smp: _Samples) -> tuple[np.ndarray, np.ndarray]:
    """For every cell, the roots its owning models predict beyond its sign changes.

    Node j owns the predictions within half a cell of it (the model is most accurate near
    its node), and within :data:`IMAG_REACH` cells of the real axis. A root predicted just
    across a cell boundary from its sign change (the model's error) shows as +1 next to -1;
    such pairs of neighbours cancel.

    Returns
    -------
    excess : ndarray of int, shape (m - 1,)
        Cell c joins samples c and c + 1; 0 for non-cells.
    guess : ndarray, shape (m - 1,)
        The one predicted root in the cell, rad/s (NaN if not exactly one): a start for the
        refinement of its bracket.
    """
    w, iv, det = smp.omega, smp.interval, smp.det
    k = w.size
    if k < 2:
        return np.zeros(0, dtype=int), np.zeros(0)
    pred = smp.pred
    cell = (iv[1:] == iv[:-1]) & (w[1:] > w[:-1])
    h = np.where(cell, np.diff(w), 0.0)
    # half-cells owned by each node, and the imaginary reach (in cells) of its predictions
    h_left = np.concatenate([[0.0], h])
    h_right = np.concatenate([h, [0.0]])
    reach = IMAG_REACH * np.maximum(h_left, h_right)
    x, y = pred.real, np.abs(pred.imag)
    offset = x - w[:, None]
    near = np.isfinite(pred) & (y <= reach[:, None])
    to_right = near & (offset >= 0) & (offset < 0.5 * h_right[:, None])
    to_left = near & (offset < 0) & (offset >= -0.5 * h_left[:, None])
    count = to_right[:-1].sum(axis=1) + to_left[1:].sum(axis=1)
    total = np.where(to_right, x, 0.0)[:-1].sum(axis=1) + np.where(to_left, x, 0.0)[1:].sum(axis=1)
    guess = np.where(cell & (count == 1), total, np.nan)
    sign = (np.sign(det[1:]) * np.sign(det[:-1]) < 0).astype(int)
    e = np.where(cell, count - sign, 0)
    # a root predicted across the boundary from its sign change
    for c in np.flatnonzero(e == 1):
        for nb in (c - 1, c + 1):
            if 0 <= nb < e.size and e[nb] == -1 and cell[nb]:
                e[c] = e[nb] = 0
                break
    return e, guess


@dataclass
class _Window:
    """A suspect window (one system, one regime interval) and what its zoom found."""

    a: float
    b: float
    interval: int
    system: int
    cells: int  # grid cells it spans (its zoom samples ZOOM_CELLS sub-cells per cell)
    brackets: list = field(default_factory=list)
    clusters: list = field(default_factory=list)


def _windows(excess: np.ndarray, smp: _Samples, first: int, last: int) -> list[tuple[int, int]]:
    """Windows (first node, last node) around the cells first..last-1 with an excess.

    Each window spans the suspect cell and its neighbours in the same interval (the model
    may have placed the roots a little off), merged where they touch.
    """
    iv = smp.interval
    cell = np.zeros(excess.size + 2, dtype=bool)
    cell[1:-1] = (iv[1:] == iv[:-1]) & (smp.omega[1:] > smp.omega[:-1])
    out: list[tuple[int, int]] = []
    for c in np.flatnonzero(excess[first:last] > 0) + first:
        lo = c - 1 if cell[c] else c  # cell c - 1 is cell[c] in the padded array
        hi = c + 2 if cell[c + 2] else c + 1
        if out and lo <= out[-1][1] and iv[lo] == iv[out[-1][1]]:
            out[-1] = (out[-1][0], max(hi, out[-1][1]))
        else:
            out.append((int(lo), int(hi)))
    return out


def _zoom(plan, systems, windows: list[_Window], stats: _Stats) -> None:
    """Resolve suspect windows in place into brackets and (rarely) unresolvable clusters.

    Each round samples every open window at ZOOM_CELLS sub-cells per cell it spans, keeps the
    sign changes of its sub-cells and opens new windows where the excess test of
    :func:`_excess` fires again at the finer scale (the linear models are then far more
    accurate); the sign changes inside those are left to them. A window narrower than
    CLUSTER_RTOL that still has an excess holds roots closer than that: they are reported
    together with the multiplicity its models predict (raised to the parity of its sign
    changes).
    """
    open_ = [(w, w.a, w.b, w.cells) for w in windows]
    for _ in range(ZOOM_ROUNDS):
        if not open_:
            return
        stats.zoom_rounds += 1
        grids = [np.linspace(a, b, ZOOM_CELLS * cells + 1) for _, a, b, cells in open_]
        following = []
        for g, (w, a, b, _) in zip(grids, open_, strict=True):
            ivs = np.full(g.size, w.interval)
            smp = _sample(plan, [systems[w.system]], g, ivs, stats)[0]
            changes = np.flatnonzero(np.sign(smp.det[1:]) * np.sign(smp.det[:-1]) < 0)
            for z in np.flatnonzero(smp.det == 0.0):
                w.clusters.append((float(g[z]), 1))
            excess, _ = _excess(smp)
            if b - a <= CLUSTER_RTOL * b:
                total = int(np.sum(np.maximum(excess, 0)) + changes.size)
                mult = total + (total - changes.size) % 2
                if mult >= 2 and np.any(excess > 0):
                    centre = 0.5 * (a + b)
                    w.clusters.append((centre, mult))
                    stats.notes.append(f"{mult} roots within {CLUSTER_RTOL:g} at {centre:.15g}")
                    continue
                excess[:] = 0
            taken = np.zeros(g.size - 1, dtype=bool)
            for lo, hi in _windows(excess, smp, 0, g.size - 1):
                taken[lo:hi] = True
                following.append((w, float(g[lo]), float(g[hi]), hi - lo))
            w.brackets += [(float(g[c]), float(g[c + 1])) for c in changes if not taken[c]]
        open_ = following
    raise SolverError("analytic", "a suspect window could not be resolved")


# ---------------------------------------------------------------------------------------------
# Refinement and the search
# ---------------------------------------------------------------------------------------------


def _det_function(plan: Plan, system: _System, stats: _Stats):
    """Elementwise f(omega, interval) = det of the equilibrated subsystem matrix."""

    def f(x, iv):
        x = np.asarray(x, dtype=float)
        shape = x.shape
        xf = x.ravel()
        ivf = np.broadcast_to(np.asarray(iv), shape).ravel().astype(int)
        if xf.size == 0:
            return np.zeros(shape)
        return _dets(plan, [system], xf, ivf, stats)[0].reshape(shape)

    return f


def _refine(plan, system, stats, lo, hi, iv, rtol: float = 1e-12) -> np.ndarray:
    """Roots in the sign-change brackets [lo, hi] (arrays), all at once."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo.size == 0:
        return np.empty(0)
    res = elementwise.find_root(
        _det_function(plan, system, stats),
        (lo, hi),
        args=(np.asarray(iv, dtype=int),),
        tolerances={
            "xatol": 0.0,
            "xrtol": max(4 * np.finfo(float).eps, REFINE_MARGIN * rtol),
            "fatol": 0.0,
            "frtol": 0.0,
        },
    )
    width = res.bracket[1] - res.bracket[0]
    bad = ~res.success & (res.f_x != 0) & (width > 16 * np.finfo(float).eps * np.abs(res.x))
    if np.any(bad):
        j = int(np.flatnonzero(bad)[0])
        raise SolverError(
            "analytic",
            f"root refinement failed in [{lo[j]!r}, {hi[j]!r}] rad/s (status {res.status[j]})",
        )
    return np.asarray(res.x, dtype=float)


@dataclass
class _Event:
    """A root to come: a bracket to refine, or a located cluster (x, multiplicity)."""

    lo: float
    hi: float
    interval: int
    system: int
    mult: int = 1
    located: bool = False  # lo is the root itself
    guess: float = math.nan  # a predicted root inside [lo, hi], if any


def _cutoff(events: list[_Event], needed: int) -> float:
    """A frequency below which the ``needed`` lowest roots surely lie (inf if too few).

    Each event's roots lie in [lo, hi], so the needed-th smallest hi (with multiplicities)
    bounds the needed-th root from above.
    """
    total = 0
    for e in sorted(events, key=lambda e: e.hi):
        total += e.mult
        if total >= needed:
            return e.hi
    return math.inf


def _search(plan, systems, needed, oversampling, stats, rtol=1e-12) -> tuple[list, float]:
    """The ``needed`` lowest non-zero roots of the subsystems together.

    Returns
    -------
    roots : list of (omega, multiplicity, system index), ascending
    w_start : float
        Where the scan began, rad/s: no root lies in (0, w_start).
    """
    r = CELLS_PER_ROOT * oversampling
    r_log = CELLS_PER_EFOLD * oversampling
    w_start = 0.999 * min(_lowest_root_bound(plan, s, stats) for s in systems)
    # (in place: the caller's accuracy probes use the same scales)
    systems[:] = [replace(s, scale=_log_scale(plan, s, w_start, stats)) for s in systems]
    g_target = _phase_count(plan, np.array([w_start]))[0] + 0.6 * needed + 1.0
    omega, interval = _nodes(plan, _grid(plan, w_start, g_target, r, r_log))
    samples = _sample(plan, systems, omega, interval, stats)
    done = 0  # cells below this have been examined
    events: list[_Event] = []
    pending: list[_Window] = []
    claimed = [0] * len(systems)  # last node of the latest window of each system
    extra = 0
    for _ in range(MAX_EXTENSIONS):
        k = samples[0].omega.size
        upto = k - 3  # the last cells wait for the next extension (their models need it)
        for si, smp in enumerate(samples):
            w, iv, d = smp.omega, smp.interval, smp.det
            cell = (iv[1:] == iv[:-1]) & (w[1:] > w[:-1])
            change = cell & (np.sign(d[1:]) * np.sign(d[:-1]) < 0)
            # the tests of a cell need the samples one either side of it: only the new part
            start = max(done - 2, 0)
            excess, guess = (
                np.concatenate([np.zeros(start, dtype=x.dtype), x])
                for x in _excess(smp.tail(start))
            )
            # a window may reach past the last extension's cells: those it covers are its
            # zoom's (an event of theirs would refine the zoom's root a second time)
            first = max(done, claimed[si])
            for c in np.flatnonzero(change[first:upto]) + first:
                events.append(_Event(w[c], w[c + 1], int(iv[c]), si, guess=guess[c]))
            for j in np.flatnonzero(d[first:upto] == 0.0) + first:
                events.append(_Event(w[j], w[j], int(iv[j]), si, located=True))
            for lo, hi in _windows(excess, smp, done, upto):
                # windows never overlap, so that no root is counted by two of them
                lo = max(lo, claimed[si])
                if hi <= lo:
                    continue
                claimed[si] = hi
                pending.append(_Window(float(w[lo]), float(w[hi]), int(iv[lo]), si, hi - lo))
        done = upto
        # zoom the suspects that could still matter, until no more do
        while True:
            cut = _cutoff(events, needed + extra)
            now = [win for win in pending if win.a < cut]
            if not now:
                break
            pending = [win for win in pending if win.a >= cut]
            stats.windows += len(now)
            _zoom(plan, systems, now, stats)
            for win in now:
                # the zoom re-found whatever the window's own cells bracketed
                events = [
                    e
                    for e in events
                    if not (
                        e.system == win.system
                        and e.interval == win.interval
                        and win.a <= e.lo
                        and e.hi <= win.b
                    )
                ]
                events += [_Event(lo, hi, win.interval, win.system) for lo, hi in win.brackets]
                events += [
                    _Event(x, x, win.interval, win.system, mult=m, located=True)
                    for x, m in win.clusters
                ]
        count = sum(e.mult for e in events)
        if count >= needed + extra:
            roots = _finish(plan, systems, events, needed + extra, stats, rtol)
            if sum(m for _, m, _ in roots) >= needed:
                stats.grid_points += int(k)
                return roots, w_start
            # a root on a breakpoint was counted from both sides: look for one more
            extra += 1
            continue
        last = float(samples[0].omega[-1])
        g_target = _phase_count(plan, np.array([last]))[0] + max(1.0, 1.2 * (needed - count))
        w_new, iv_new = _nodes(plan, _grid(plan, last, g_target, r, r_log))
        # the first point repeats the old end
        more = _sample(plan, systems, w_new[1:], iv_new[1:], stats, previous=samples)
        samples = [old.extend(new) for old, new in zip(samples, more, strict=True)]
    raise SolverError(
        "analytic",
        f"found only {sum(e.mult for e in events)} of {needed} roots after extending the scan",
    )


def _tighten(events: list[_Event], plan, systems, stats: _Stats) -> None:
    """Narrow brackets in place around their predicted roots, checked by one evaluation.

    The local linear models place a lone root to about 1e-3 of a cell; a bracket of
    TIGHT_BRACKET cells around the guess, whose ends are evaluated (all at once) and keep the
    sign change, saves the refinement several iterations. Where the check fails, the part of
    the old bracket that still changes sign is kept.
    """
    todo = [e for e in events if math.isfinite(e.guess) and e.lo < e.guess < e.hi]
    if not todo:
        return
    half = np.array([TIGHT_BRACKET * (e.hi - e.lo) for e in todo])
    guess = np.array([e.guess for e in todo])
    lo = np.maximum([e.lo for e in todo], guess - half)
    hi = np.minimum([e.hi for e in todo], guess + half)
    ivs = np.array([e.interval for e in todo])
    start = np.array([e.lo for e in todo])
    dets = _dets(
        plan, systems, np.concatenate([lo, hi, start]), np.concatenate([ivs, ivs, ivs]), stats
    )
    n = len(todo)
    for k, e in enumerate(todo):
        det = dets[e.system]
        f_lo, f_hi, s_lo = np.sign(det[k]), np.sign(det[n + k]), np.sign(det[2 * n + k])
        if f_lo == 0.0 or f_hi == 0.0 or s_lo == 0.0:
            continue
        if f_lo == s_lo and f_hi != s_lo:
            e.lo, e.hi = float(lo[k]), float(hi[k])
        elif f_lo != s_lo:
            e.hi = float(lo[k])
        else:
            e.lo = float(hi[k])


def _finish(
    plan, systems, events: list[_Event], needed: int, stats: _Stats, rtol: float = 1e-12
) -> list:
    """Refine every event that may hold one of the ``needed`` lowest roots; merge breakpoint
    duplicates. Returns (omega, multiplicity, system) ascending (perhaps more than needed)."""
    cut = _cutoff(events, needed)
    chosen = [e for e in events if e.lo <= cut]
    _tighten([e for e in chosen if not e.located], plan, systems, stats)
    roots = []
    for si, system in enumerate(systems):
        mine = [e for e in chosen if e.system == si and not e.located]
        x = _refine(
            plan,
            system,
            stats,
            [e.lo for e in mine],
            [e.hi for e in mine],
            [e.interval for e in mine],
            rtol,
        )
        roots += [(float(v), e.mult, si, e.interval) for v, e in zip(x, mine, strict=True)]
        roots += [(e.lo, e.mult, si, e.interval) for e in chosen if e.system == si and e.located]
    roots.sort()
    merged: list[tuple[float, int, int, int]] = []
    for x, m, si, iv in roots:
        if merged:
            x0, m0, s0, iv0 = merged[-1]
            # the same root seen from the two bases of a breakpoint
            if s0 == si and iv0 != iv and abs(x - x0) <= MERGE_RTOL * x:
                merged[-1] = (x0, max(m0, m), si, iv0)
                continue
        merged.append((x, m, si, iv))
    return [(x, m, si) for x, m, si, _ in merged]


# ---------------------------------------------------------------------------------------------
# The accuracy of each root
# ---------------------------------------------------------------------------------------------


def _accuracy(
    plan, systems, roots: list, stats: _Stats, rtol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The estimated relative accuracy of each found root (omega, multiplicity, system).

    Measured around the root as for the dynamic-stiffness method (:mod:`analytic.probes`),
    the sign test being det's (it must change across root (1 -/+ d)), and at least the
    error the elimination of det itself can put into the root (:func:`_elimination_error`,
    smooth in omega, so that no probe sees it); at least the rtol asked. A root several
    models located within CLUSTER_RTOL (a multiple root) is known to that.

    Returns
    -------
    stated : ndarray, shape (len(roots),)
    probed : ndarray, shape (len(roots),)
        What the probes alone measured (0 for a multiple root): how far below rtol the
        statement could go.
    elimination : ndarray, shape (len(roots),)
        The bound of :func:`_elimination_error` (0 for a multiple root).
    """
    omega = np.array([x for x, _, _ in roots], dtype=float)
    mult = np.array([m for _, m, _ in roots], dtype=int)
    system = np.array([si for _, _, si in roots], dtype=int)
    out = np.full(omega.size, max(rtol, 4.0 * np.finfo(float).eps))
    out[mult > 1] = np.maximum(out[mult > 1], CLUSTER_RTOL)
    probed = np.zeros(omega.size)
    single = np.flatnonzero(mult == 1)
    if single.size == 0:
        return out, probed, probed.copy()
    # the relative distance to the nearest other root (of any system): the secants'
    # truncation is about d^2 / room
    order = np.argsort(omega)
    gaps = np.diff(omega[order])
    near = np.empty(omega.size)
    near[order] = np.minimum(np.r_[np.inf, gaps], np.r_[gaps, np.inf])
    near = np.where(np.isfinite(near), near, omega)
    w, sy, room = omega[single], system[single], near[single] / omega[single]
    bps = plan.breakpoints

    def probe(index: np.ndarray, steps: np.ndarray):
        rows, cols, d, x_lo, x_hi = pairs(w[index], room[index], steps)
        fails = np.zeros((index.size, steps.size), dtype=bool)
        dist = np.zeros((index.size, steps.size))
        if rows.size == 0:
            return fails, dist
        at = index[rows]
        iv = plan.interval_of(w[at])
        f_lo, f_hi = np.zeros(rows.size), np.zeros(rows.size)
        for si in np.unique(sy[at]):
            sel = np.flatnonzero(sy[at] == si)
            f = _det_function(plan, systems[si], stats)
            vals = f(np.concatenate([x_lo[sel], x_hi[sel]]), np.concatenate([iv[sel], iv[sel]]))
            f_lo[sel], f_hi[sel] = vals[: sel.size], vals[sel.size :]
        # (signs are compared within one regime interval only)
        inside = np.searchsorted(bps, x_lo, side="right") == np.searchsorted(bps, x_hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = f_hi / f_lo
        fails[rows, cols] = ~(ratio < 0) & inside
        dist[rows, cols] = secant_distance(w[at], d, room[at], x_lo, x_hi, ratio, bps)
        return fails, dist

    probed[single] = measured(single.size, probe)
    elimination = np.zeros(omega.size)
    elimination[single] = _elimination_error(plan, systems, w, sy, room, plan.interval_of(w), stats)
    out[single] = np.maximum(out[single], np.maximum(probed[single], elimination[single]))
    return out, probed, elimination


def _elimination_error(plan, systems, w, sy, room, iv, stats: _Stats) -> np.ndarray:
    """The relative error the LU factorisation of the determinant puts into each root.

    det is computed from P A = L U of the scaled matrix A, which is exact for A + E with
    |E| <= eps |L| |U| (entrywise, to first order; P^T |L| |U| in A's row order). At a simple
    root with left and right null vectors y, x (by inverse iteration on the same LU; the
    singular vectors of the smallest singular value where a pivot is exactly 0), E moves
    the zero of det by y^T E x / (y^T A' x), so the relative error is at most

        eps (|y|^T P^T |L|) (|U| |x|) / |omega y^T A' x|,

    with omega A' the central difference of A (one fixed scaling, the root's) over
    omega (1 -/+ h). Where the elimination combines large entries to resolve a root that
    lives in small ones (a soft spring or a light body far below the links' own
    frequencies), that error is smooth in omega, so no probe around the root sees it: on
    the arm of test_accuracy.py's soft_springs_behind_a_stout_tube the root was 9.5e-9 off
    (the exact determinant of the very same double entries has its zero 1e-16 from the
    reference, so the entries are right) while the probes said 3.3e-9; this bound says
    2.6e-7. On well-conditioned arms it is about 1e-15.

    Parameters
    ----------
    w, sy, room, iv : ndarray, shape (k,)
        The roots (rad/s), their systems, relative distances to the nearest other root and
        regime intervals.

    Returns
    -------
    ndarray, shape (k,)
    """
    from analytic.linalg import lapack

    out = np.zeros(w.size)
    if w.size == 0:
        return out
    eps = np.finfo(float).eps
    h = np.minimum(DIFF_STEP, room / 8.0)
    step = max(1, _chunk(plan) // 3)
    getrf, getrs = lapack().dgetrf, lapack().dgetrs
    for a in range(0, w.size, step):
        part = np.arange(a, min(a + step, w.size))
        k = part.size
        x = np.concatenate([w[part], w[part] * (1.0 - h[part]), w[part] * (1.0 + h[part])])
        mc, size = _raw(plan, x, np.tile(iv[part], 3), stats)
        raw = mc * size[:, None, :]
        for si in np.unique(sy[part]):
            sel = np.flatnonzero(sy[part] == si)
            system = systems[si]
            col = size[sel][:, system.cols][:, None, :]
            at, lo, hi = (_sub(raw[j * k + sel], system) / col for j in range(3))
            rn = _row_norms(at)[:, :, None]
            at, lo, hi = at / rn, lo / rn, hi / rn
            bound, slope = np.empty(sel.size), np.empty(sel.size)
            for r in range(sel.size):
                lu, piv, _ = getrf(at[r])
                y, xv = _null_pair(lu, piv, getrs)
                if not (np.all(np.isfinite(y)) and np.all(np.isfinite(xv))):
                    # an exactly zero pivot (the root is where det rounds to 0): the SVD
                    left, _, right = np.linalg.svd(at[r])
                    y, xv = left[:, -1], right[-1]
                slope[r] = abs(y @ (hi[r] - lo[r]) @ xv) / (2.0 * h[part][sel][r])
                perm = np.arange(lu.shape[0])
                for i, p in enumerate(piv):
                    perm[i], perm[p] = perm[p], perm[i]
                lower = np.abs(np.tril(lu, -1)) + np.eye(lu.shape[0])
                bound[r] = (np.abs(y)[perm] @ lower) @ (np.abs(np.triu(lu)) @ np.abs(xv))
            with np.errstate(divide="ignore", invalid="ignore"):
                out[part[sel]] = np.where(slope > 0, eps * bound / slope, np.inf)
    return out


def _null_pair(lu: np.ndarray, piv: np.ndarray, getrs) -> tuple[np.ndarray, np.ndarray]:
    """Unit left and right null vectors (y, x) of the matrix whose LU factors (LAPACK
    ``dgetrf``) are ``lu``, ``piv``, at a simple root: NULL_ITERATIONS steps of inverse
    iteration from a vector of ones (each step multiplies the null direction's share by
    sigma_2 / sigma_1, which is 1e13 and more at a root refined to 1e-15), O(d^2) a step
    instead of the SVD's O(d^3)."""
    x = np.ones(lu.shape[0])
    y = np.ones(lu.shape[0])
    for _ in range(NULL_ITERATIONS):
        x = getrs(lu, piv, x)[0]
        x /= np.linalg.norm(x)
        y = getrs(lu, piv, y, trans=1)[0]
        y /= np.linalg.norm(y)
    return y, x


#: Inverse iteration steps of :func:`_null_pair`.
NULL_ITERATIONS = 3


# ---------------------------------------------------------------------------------------------
# Modes
# ---------------------------------------------------------------------------------------------


def _rigid_vectors(plan: Plan, size: np.ndarray) -> np.ndarray:
    """The rigid-body modes' coefficients (:func:`analytic.paper.matrix.rigid_body_coefficients`),
    orthonormal in the column-sized coordinates of :func:`_raw` at 0 Hz (``size``, shape
    (6 n,)) as the singular vectors of the other roots are, each of unit norm; shape
    (p, 6 n)."""
    q, _ = np.linalg.qr((rigid_body_coefficients(plan) * size[None, :]).T)
    c = q.T / size[None, :]
    return c / np.linalg.norm(c, axis=1, keepdims=True)


def _null_vectors(me: np.ndarray, cscale: np.ndarray, count: int) -> tuple[np.ndarray, ...]:
    """The ``count`` null vectors (unit coefficient vectors) of equilibrated matrices.

    Parameters
    ----------
    me : ndarray, shape (m, d, d)
    cscale : ndarray, shape (m, d)
        Column factors of the equilibration: the coefficients are cscale * y.
    count : int

    Returns
    -------
    vectors : ndarray, shape (m, count, d)
        Smallest singular value first.
    sv : ndarray, shape (m, d)
        Singular values, ascending.
    """
    _, sv, vt = np.linalg.svd(me)
    y = vt[:, ::-1][:, :count]  # (m, count, d)
    c = y * cscale[:, None, :]
    return c / np.linalg.norm(c, axis=-1, keepdims=True), sv[:, ::-1]


def find_modes(
    plan: Plan, *, modes: int, oversampling: float, decouple: bool, rtol: float = 1e-12
) -> ExactModes:
    """See :func:`analytic.paper.natural_modes`."""
    stats = _Stats()
    systems = _systems(plan, decouple)
    n_zero = min(plan.n_pins, modes)
    needed = modes - n_zero
    roots: list[tuple[float, int, int]] = []
    bound = math.nan
    if needed > 0:
        roots, bound = _search(plan, systems, needed, oversampling, stats, rtol)
    kept, total = [], 0
    for root in roots:
        if total >= needed:
            break
        kept.append(root)
        total += root[1]
    roots = kept
    accuracy, probed, elimination = _accuracy(plan, systems, roots, stats, rtol)
    # (omega, multiplicity, system) of every distinct root, rigid-body modes first
    pinned = [i for i, s in enumerate(systems) if s.pins] or [len(systems) - 1]
    distinct = ([(0.0, plan.n_pins, pinned[0])] if n_zero else []) + roots
    omega_d = np.array([x for x, _, _ in distinct])
    mult_d = np.array([m for _, m, _ in distinct], dtype=int)
    owner = np.repeat(np.arange(len(distinct)), mult_d)[:modes]
    coeffs = np.zeros((owner.size, plan.size))
    residuals = np.zeros(owner.size)
    sv_low = np.full((len(distinct), 2), np.inf)  # sigma_mult and sigma_(mult + 1)
    first = np.concatenate([[0], np.cumsum(mult_d)])
    step = _chunk(plan)
    # the null vectors root by root in chunks: one chunk's matrices and SVDs at a time
    for a in range(0, len(distinct), step):
        part = np.arange(a, min(a + step, len(distinct)))
        raw, size = _raw(plan, omega_d[part], plan.interval_of(omega_d[part]), stats)
        for si, system in enumerate(systems):
            idx = np.array([j for j in part if distinct[j][2] == si], dtype=int)
            if idx.size == 0:
                continue
            loc = idx - a
            me, cols = _equilibrate(_sub(raw[loc], system))
            count = int(mult_d[idx].max())
            c, sv = _null_vectors(me, 1.0 / (cols * size[loc][:, system.cols]), count)
            for r, j in enumerate(idx):
                mult = int(mult_d[j])
                sv_low[j] = [sv[r, mult - 1], sv[r, mult] if mult < sv.shape[1] else np.inf]
                rows = np.arange(first[j], first[j] + mult)
                rows = rows[rows < owner.size]
                if distinct[j][0] == 0.0:
                    # the rigid-body modes from the kinematics: no singular value of M(0)
                    # has to be told from the small one of a soft elastic mode
                    vec = _rigid_vectors(plan, size[loc[r]])[: rows.size]
                else:
                    vec = np.zeros((rows.size, plan.size))
                    vec[:, system.cols] = c[r, : rows.size]
                coeffs[rows] = vec
                m_full = raw[loc[r]] * size[loc[r]][None, :]
                norm = np.linalg.norm(m_full, ord=2)
                residuals[rows] = np.linalg.norm(vec @ m_full.T, axis=1) / (
                    norm * np.linalg.norm(vec, axis=1)
                )
    smallest, gaps = [], []
    for j, (_, mult, _) in enumerate(distinct):
        for _ in range(mult):
            smallest.append(float(sv_low[j, 0]))
            nxt = sv_low[j, 1]
            gaps.append(float(nxt) if math.isfinite(nxt) else None)
    keep = slice(0, modes)
    omega = omega_d[owner]
    # coincident roots of the axial and bending determinants make one multiple root
    group = np.concatenate([[0], np.cumsum(np.diff(omega) > MERGE_RTOL * omega[1:])])
    mults = [int(np.sum(group == g)) for g in group]
    index = owner
    acc_all = np.concatenate([[0.0] if n_zero else [], accuracy])[index]
    probed_all = np.concatenate([[0.0] if n_zero else [], probed])[index]
    elimination_all = np.concatenate([[0.0] if n_zero else [], elimination])[index]
    # a loose refinement tolerance leaves the null vector a residual of its order
    limit = max(RESIDUAL_LIMIT, RESIDUAL_PER_RTOL * rtol)
    bad = np.flatnonzero(residuals > limit)
    if bad.size:
        j = int(bad[0])
        raise SolverError(
            "analytic",
            f"null vector residual {residuals[j]:.3g} exceeds {limit:g}",
            mode=j + 1,
        )
    return ExactModes(
        omega=omega,
        coefficients=coeffs.reshape(len(omega), plan.n, 6),
        details={
            "accuracy": [float(x) for x in acc_all],
            "probed_accuracy": [float(x) for x in probed_all],
            "elimination_error": [float(x) for x in elimination_all],
            "residuals": [float(x) for x in residuals],
            "max_residual": float(residuals.max()),
            "multiplicities": mults,
            "null_singular_value": smallest[keep],
            "next_singular_value": gaps[keep],
            "decoupled": len(systems) > 1 or (plan.decoupled and decouple),
            "grid_points": stats.grid_points,
            "evaluations": stats.evaluations,
            "lowest_root_bound_rad_s": bound if math.isfinite(bound) else None,
            "suspect_windows": stats.windows,
            "zoom_rounds": stats.zoom_rounds,
            "notes": list(stats.notes),
        },
    )


def _residuals(m: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """||M_j c_j|| / (||M_j||_2 ||c_j||) of every mode, shape (m,).

    Parameters
    ----------
    m : ndarray, shape (m, d, d)
        The (row-scaled, not equilibrated) characteristic matrix at each mode's frequency.
    coeffs : ndarray, shape (m, d)
    """
    mc = np.einsum("mij,mj->mi", m, coeffs)
    norm = np.linalg.norm(m, ord=2, axis=(1, 2))
    return np.linalg.norm(mc, axis=1) / (norm * np.linalg.norm(coeffs, axis=1))
