"""The assembled dynamic stiffness of a chain factored link by link, from the tip inwards.

In the deformation coordinates of :mod:`analytic.dynamic_stiffness.dofs` the assembled matrix K is
dense (every joint's translation depends on all the links before it), so forming and
factoring it costs O(n^3). But the chain is a chain: ordering the DOFs from the tip inwards,
(e_n, b_n, r_n), dpsi_n, (e_{n-1}, b_{n-1}, r_{n-1}), ..., psi1(0), a block LDL^T of K needs only
the 3x3 condensed dynamic stiffness Z_i of the outer part (links i..n with their bodies and
joints) at the start of link i, in the frame of link i:

- stage i eliminates link i's deformation coordinates d_i (and the basis coefficients and
  multipliers of its blocks kept in bordered form,
  :func:`analytic.dynamic_stiffness.bordered.bordered`) with its start X_i = (U_i(0), V_i(0),
  Psi_i(0)) held: its pivot block is E_i = E0_i + P^T Zb_i P, E0_i the member's own matrix on those
  unknowns and Zb_i the outer part plus link i's tip body on the end Y_i = R X_i + P d_i of link i
  (R the rigid-body transfer over L_i);
- an elastic joint i eliminates its rotation dpsi_i with the pivot Z_i[Psi, Psi] + k_i;
- an elastic shoulder ends with the pivot Z_1[Psi, Psi] + k_1.

By Haynsworth's inertia additivity the negative eigenvalues of K (of the bordered matrix)
are the sums of those of the pivots, and det K is their product: J(omega) and the function
whose roots the refinement finds, in O(n), for a whole batch of frequencies at once (a loop
over the links, numpy over the frequencies). The condensation keeps the precision of the
deformation coordinates: with Y2 = E^{-1} P^T Zb, the series combination
Zb - Zb P E^{-1} P^T Zb of the outer part and link i is taken as E0 Y2 (on the link's own
unknowns), never as a difference of Zb-sized terms, so a soft link in front of a heavy or
stiff outer part costs no precision.

The same stages give the mode vectors by back substitution (:func:`chain_modes`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from analytic.dynamic_stiffness.stiffness import MemberEval, border, without_blocks
from analytic.linalg import ldl_inertia
from analytic.member.constants import exact_cos_sin_deg
from flexmodes.model import Manipulator


@dataclass(frozen=True)
class Chain:
    """The frequency-independent data of the link-by-link factorisation.

    Attributes
    ----------
    n : int
    d_local : ndarray of int, shape (k_d,)
        Indices of a link's deformation coordinates within its local (U0, V0, Psi0, e, b, r):
        (3, 4, 5), or (4, 5) for inextensible links.
    d_scale : ndarray, shape (n, k_d)
        Static stiffness sizes of those coordinates (E S / L, 12 E I / L^3, 4 E I / L): the
        pivots are factored as diag(d_scale)^-1/2 E diag(d_scale)^-1/2 (a congruence).
    p_rows : ndarray of int, shape (k_d,)
        Which of (U, V, Psi) at the link's end each deformation coordinate moves.
    length, tip_mass, tip_inertia : ndarray, shape (n,)
    cos, sin : ndarray, shape (n, P) or (n,)
        Of theta_{i+1} for the joint after link i (entry n - 1 unused); a trailing posture
        axis when several postures share one chain.
    joint_k : tuple of (float or None)
        k_T of joint i+1 after link i (index n - 1 unused); None for rigid.
    shoulder_k : float or None
    """

    n: int
    d_local: np.ndarray
    d_scale: np.ndarray
    p_rows: np.ndarray
    length: np.ndarray
    tip_mass: np.ndarray
    tip_inertia: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    joint_k: tuple
    shoulder_k: float | None


def chain(manipulator: Manipulator, theory: str, angles_deg: np.ndarray | None = None) -> Chain:
    """The :class:`Chain` of ``manipulator``; ``angles_deg`` (P, n - 1) gives P postures
    (theta_2 ... theta_n) instead of the manipulator's own."""
    n = manipulator.n_links
    links = manipulator.links
    rigid_axial = theory == "inextensible"
    d_local = np.array([4, 5] if rigid_axial else [3, 4, 5])
    p_rows = np.array([1, 2] if rigid_axial else [0, 1, 2])
    length = np.array([link.length for link in links])
    ei = np.array([link.EI for link in links])
    es = np.array([link.ES for link in links])
    sizes = [12.0 * ei / length**3, 4.0 * ei / length]
    if not rigid_axial:
        sizes.insert(0, es / length)
    if angles_deg is None:
        angles = np.array([[j.angle_deg for j in manipulator.joints[1:]]])
    else:
        angles = np.asarray(angles_deg, dtype=float)
        if angles.ndim != 2:
            angles = angles.reshape(-1, n - 1)
    c, s = exact_cos_sin_deg(angles)
    cos = np.concatenate([c.T, np.ones((1, angles.shape[0]))], axis=0)
    sin = np.concatenate([s.T, np.zeros((1, angles.shape[0]))], axis=0)
    if angles_deg is None:
        cos, sin = cos[:, 0], sin[:, 0]
    inner = tuple(
        None if manipulator.joints[i + 1].is_rigid else float(manipulator.joints[i + 1].stiffness)
        for i in range(n - 1)
    )
    joint_k = (*inner, None)
    shoulder = manipulator.joints[0]
    return Chain(
        n=n,
        d_local=d_local,
        d_scale=np.stack(sizes, axis=1),
        p_rows=p_rows,
        length=length,
        tip_mass=np.array([link.tip_mass for link in links]),
        tip_inertia=np.array([link.tip_inertia for link in links]),
        cos=cos,
        sin=sin,
        joint_k=joint_k,
        shoulder_k=None if shoulder.is_rigid else float(shoulder.stiffness),
    )


def small_inertia(e: np.ndarray, det_sign: np.ndarray) -> np.ndarray:
    """Negative eigenvalues of symmetric 2x2 or 3x3 matrices (m, k, k) given the signs of
    their determinants, shape (m,) of int.

    Formulation: docs/FORMULATION.md (L.4).

    The eigenvalues are the roots of the characteristic polynomial; all real, so by
    Descartes' rule the negative ones are the sign changes of (1, c_2, c_1, c_0), c_2 the
    trace, c_1 the sum of the principal 2x2 minors, c_0 the determinant (a 2x2 matrix: one
    negative where the determinant is, else two where the trace is). The determinant's sign
    is taken from LU, accurate to the small pivot; the others are far from 0 unless two
    eigenvalues are (checked against symmetric eigenvalues on 8e5 random matrices: they agree
    wherever the smallest eigenvalue exceeds 1e-16 of the largest).
    """
    if e.shape[-1] == 2:
        return np.where(det_sign < 0, 1, np.where(e[:, 0, 0] + e[:, 1, 1] < 0, 2, 0))
    a00, a11, a22 = e[:, 0, 0], e[:, 1, 1], e[:, 2, 2]
    a01, a02, a12 = e[:, 0, 1], e[:, 0, 2], e[:, 1, 2]
    c2 = np.sign(a00 + a11 + a22)
    c1 = np.sign(a00 * a11 - a01 * a01 + a00 * a22 - a02 * a02 + a11 * a22 - a12 * a12)
    out = np.zeros(e.shape[0], dtype=int)
    last = np.ones(e.shape[0])
    for c in (c2, c1, det_sign):
        change = (c != 0) & (c != last)
        out += change
        last = np.where(c != 0, c, last)
    return out


def condense_joint(z: np.ndarray, pivot: np.ndarray, k: float) -> np.ndarray:
    """The condensed stiffness (m, 3, 3) of an outer part ``z`` behind an elastic joint of
    spring ``k`` (0: a pin), its rotation eliminated: z - z_psi z_psi^T / pivot with
    pivot = z[Psi, Psi] + k.

    Formulation: docs/FORMULATION.md (L.2).

    The rotation row and column are the series combination of the spring and the outer
    part, z[Psi, :] k / pivot, never the difference z[Psi, :] - z[Psi, Psi] z[Psi, :] /
    pivot: through a pin (k = 0) no moment passes, exactly, and through a soft spring only
    the spring's share. The difference would leave eps times the outer part's rotational
    inertia (a heavy body beyond a pin) as a spurious moment stiffness, which on a slender
    link before the joint moved roots by 3.6e-4 (a 0.1 mm wire carrying a 1441 kg body
    through a pin; the count was noise over 1e-3 of the root).
    """
    zp = z[:, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = z - zp[:, :, None] * zp[:, None, :] / pivot[:, None, None]
        share = k / pivot
    out[:, 2, :] = z[:, 2, :] * share[:, None]
    out[:, :, 2] = z[:, :, 2] * share[:, None]
    return out


@dataclass
class Stage:
    """What back substitution needs of stage i (link i): its unknowns v = (d_i, bordered
    coefficients and multipliers) follow from its start X_i as v = -(Y1 + Y2 R) X_i."""

    e_hat: np.ndarray  # (m, ks, ks) the scaled pivot block
    scale: np.ndarray  # (ks,) v = scale * v_hat
    y1: np.ndarray | None  # (m, ks, 3) E^-1 B0^T
    y2: np.ndarray | None  # (m, ks, 3) E^-1 P^T Zb
    # elastic joint before link i (the shoulder for link 0): the pivot Z_i[Psi, Psi] + k and
    # the column Z_i[:, Psi] (the joint rotation follows from X' as -Z[:, Psi] . X' / pivot)
    joint_pivot: np.ndarray | None
    joint_z: np.ndarray | None


class Factored(NamedTuple):
    """What :func:`factor` gives at m frequencies."""

    #: Negative eigenvalues of K (the bordered matrix's, less the bordered blocks' shift), (m,).
    neg: np.ndarray
    #: Sign of det B / prod det D_p (D_p the bordered blocks' end matrices, scaled), (m,).
    sign: np.ndarray
    #: log |det B / prod det D_p|, (m,).
    logabs: np.ndarray
    #: The stages for :func:`chain_modes` (tip first), when kept.
    stages: list[Stage] | None
    #: The condensed stiffness of the whole chain at the shoulder, (m, 3, 3), for an elastic
    #: shoulder (None for a rigid one, whose last pivot ends the factorisation).
    z1: np.ndarray | None


def factor(
    ch: Chain,
    omega: np.ndarray,
    members: MemberEval,
    mask: np.ndarray,
    *,
    keep: bool = False,
    posture: np.ndarray | None = None,
) -> Factored:
    """Inertia and log |det| of the (bordered) dynamic stiffness, link by link.

    Formulation: docs/FORMULATION.md (L.1, L.3).

    Parameters
    ----------
    ch : Chain
        With one posture, or P postures (then ``omega`` has shape (P * m0,), posture-major:
        the cos/sin of posture p serve omega[p * m0:(p + 1) * m0], unless ``posture`` says
        otherwise).
    omega : ndarray, shape (m,)
    members : MemberEval
        The members at omega.
    mask : ndarray of bool, shape (m, n, 2)
        Blocks kept in bordered form at each frequency.
    keep : bool
        Keep the stages for :func:`chain_modes`.
    posture : ndarray of int, shape (m,), optional
        The posture of each frequency (for a chain of P postures).

    Returns
    -------
    Factored
        ``neg``, ``sign``, ``logabs`` (det B / prod det D_p changes sign at the roots only),
        ``stages`` and ``z1``.
    """
    m = omega.size
    w2 = omega**2
    cos, sin = ch.cos, ch.sin
    if posture is not None:
        cos, sin = cos[:, posture], sin[:, posture]
    elif cos.ndim == 2:
        reps = m // cos.shape[1]
        cos, sin = np.repeat(cos, reps, axis=1), np.repeat(sin, reps, axis=1)
    neg = np.zeros(m, dtype=int)
    logabs = np.zeros(m)
    sign = np.ones(m)
    stages: list[Stage] = []
    w = np.zeros((m, 3, 3))  # outer part on Y of the current link
    for i in range(ch.n - 1, -1, -1):
        body = np.zeros((m, 3, 3))
        body[:, 0, 0] = body[:, 1, 1] = -w2 * ch.tip_mass[i]
        body[:, 2, 2] = -w2 * ch.tip_inertia[i]
        zb = w + body
        e0, b0, a0, blocks, _ = _stage_matrices(ch, members, mask, i, neg, sign, logabs)
        e_hat, s, la = _pivot(ch, e0, zb, i, bool(blocks), neg, sign, logabs)
        if i == 0 and ch.shoulder_k is None:
            if keep:
                stages.append(Stage(e_hat, s, None, None, None, None))
            return Factored(neg, sign, logabs, stages[::-1] if keep else None, None)
        # (e_hat comes back replaced by I where it was singular)
        z, y1, y2, e_hat = _condensed(ch, e_hat, s, la, e0, b0, a0, zb, i, logabs)
        if i == 0:
            piv = z[:, 2, 2] + ch.shoulder_k
            neg += piv < 0
            sign *= np.where(piv < 0, -1.0, 1.0)
            with np.errstate(divide="ignore"):
                logabs += np.log(np.abs(piv))
            if keep:
                stages.append(Stage(e_hat, s, y1, y2, piv, z[:, :, 2].copy()))
            return Factored(neg, sign, logabs, stages[::-1] if keep else None, z)
        # the joint before link i (joint i + 1 in 1-based numbering, after link i - 1)
        kj = ch.joint_k[i - 1]
        joint_piv, joint_z = None, None
        if kj is not None:
            joint_piv = z[:, 2, 2] + kj
            joint_z = z[:, :, 2].copy()
            neg += joint_piv < 0
            sign *= np.where(joint_piv < 0, -1.0, 1.0)
            with np.errstate(divide="ignore"):
                logabs += np.log(np.abs(joint_piv))
            z = condense_joint(z, joint_piv, kj)
        if keep:
            stages.append(Stage(e_hat, s, y1, y2, joint_piv, joint_z))
        w = _turned(z, cos[i - 1], sin[i - 1])
    raise AssertionError("unreachable")  # pragma: no cover


def _stage_matrices(ch: Chain, members: MemberEval, mask: np.ndarray, i: int, neg, sign, logabs):
    """Link i's own matrices on its unknowns (its deformation coordinates d_i, then the
    coefficients and multipliers of its blocks kept in bordered form): E0 (m, k, k), the
    coupling B0 to its start X_i (m, 3, k) and A0 on X_i (m, 3, 3), with the bordered blocks
    and the size k. The bordered blocks' det D_p and inertia shift go into ``neg``, ``sign``
    and ``logabs`` (in place)."""
    m = mask.shape[0]
    kd = ch.d_local.size
    xs = np.array([0, 1, 2])
    kinds = [kind for kind in (0, 1) if mask[:, i, kind].any()]
    k_loc = members.local_rel[:, i]
    if kinds:
        k_loc = without_blocks(k_loc, mask[:, i])
    borders, size = [], kd
    for kind in kinds:
        bd = border(members, np.array([i]), kind)
        borders.append((kind, size, bd))
        size += 2 * bd.rows.size
    e0 = np.zeros((m, size, size))
    b0 = np.zeros((m, 3, size))
    e0[:, :kd, :kd] = k_loc[:, ch.d_local[:, None], ch.d_local[None, :]]
    b0[:, :, :kd] = k_loc[:, xs[:, None], ch.d_local[None, :]]
    a0 = k_loc[:, xs[:, None], xs[None, :]]
    blocks = []
    for kind, off, bd in borders:
        k = bd.rows.size
        on = mask[:, i, kind, None]  # (m, 1)
        # G_p on the member's own end vector: unit rows of its block
        g = bd.coupling(np.eye(6)[None])[0]  # (k, 6)
        lam = slice(off + k, off + 2 * k)
        e0[:, off : off + 2 * k, off : off + 2 * k] = bd.matrix(on)[:, 0]
        on3 = on[:, :, None]
        gd = g[:, ch.d_local]
        e0[:, lam, :kd] = -gd[None] * on3
        e0[:, :kd, lam] = -gd.T[None] * on3
        b0[:, :, lam] = -g[:, xs].T[None] * on3
        # the bordered blocks' det D_p, divided out of det B
        sign *= np.where(on[:, 0], bd.d_sign[:, 0], 1.0)
        logabs -= np.where(on[:, 0], bd.d_log[:, 0], 0.0)
        neg -= k  # the bordered (or filler) rows add inertia (k, k)
        blocks.append((kind, off, k))
    return e0, b0, a0, blocks, size


def _pivot(ch: Chain, e0: np.ndarray, zb: np.ndarray, i: int, bordered: bool, neg, sign, logabs):
    """Link i's pivot block E = E0 + P^T Zb P, scaled by ``s`` (shape (k,)) to E_hat, its
    inertia and log |det| added to ``neg``, ``sign`` and ``logabs`` (in place); returns
    E_hat, s and the pivot's log |det| (m,) (NaN at a frequency on a member's pole)."""
    kd = ch.d_local.size
    size = e0.shape[-1]
    pz = zb[:, ch.p_rows[:, None], ch.p_rows[None, :]]
    e = e0.copy()
    e[:, :kd, :kd] += pz
    s = np.ones(size)
    s[:kd] = 1.0 / np.sqrt(ch.d_scale[i])
    e_hat = e * s[None, :, None] * s[None, None, :]
    # a trial frequency on a member's pole (or what follows from one): no number; the
    # caller steps off it
    bad = ~np.all(np.isfinite(e_hat), axis=(1, 2))
    if np.any(bad):
        e_hat[bad] = np.eye(size)
        logabs[bad] = np.nan
    if bordered:
        # the bordered pivot (zero diagonal block, entries of both signs): inertia and
        # determinant from Bunch-Kaufman LDL^T, whose pivoting keeps the small pivot that
        # the root makes accurate (a symmetric eigensolver is only good to eps ||E|| there,
        # which moved roots by 1e-12 near member poles)
        ng, la = ldl_inertia(e_hat)
    else:
        # a 3x3 (2x2) pivot on statically scaled coordinates: its determinant from LU
        # (accurate to the small pivot), its inertia in closed form from that sign
        sd, la = np.linalg.slogdet(e_hat)
        ng = small_inertia(e_hat, sd)
    neg += ng
    sign *= np.where(ng % 2 == 0, 1.0, -1.0)
    logabs += la
    return e_hat, s, la


def _condensed(ch: Chain, e_hat, s, la, e0, b0, a0, zb, i: int, logabs):
    """The chain from link i to the tip condensed onto link i's start X_i: Z (m, 3, 3), with
    Y1 = E^-1 B0^T and Y2 = E^-1 P^T Zb (m, k, 3) for back substitution, and E_hat; a pivot
    singular at a trial frequency is replaced by I there and marks ``logabs`` NaN (in
    place)."""
    m, size = e_hat.shape[0], e_hat.shape[-1]
    kd = ch.d_local.size
    # condensation onto X_i
    rhs = np.zeros((m, size, 6))
    rhs[:, :, 0:3] = np.swapaxes(b0, -1, -2)
    rhs[:, :kd, 3:6] = zb[:, ch.p_rows, :]
    # a pivot exactly singular at a trial frequency (a part of the chain on its own
    # resonance): no condensation; marked so that the caller steps off the frequency
    singular = ~np.isfinite(la)
    try:
        if np.any(singular):
            raise np.linalg.LinAlgError
        y = np.linalg.solve(e_hat, rhs * s[None, :, None]) * s[None, :, None]
    except np.linalg.LinAlgError:
        # (LDL^T's pivoting may pass a matrix on which LU breaks down)
        singular |= np.linalg.slogdet(e_hat)[0] == 0
        e_hat = np.where(singular[:, None, None], np.eye(size), e_hat)
        logabs[singular] = np.nan
        y = np.linalg.solve(e_hat, rhs * s[None, :, None]) * s[None, :, None]
    y1, y2 = y[:, :, 0:3], y[:, :, 3:6]
    length = ch.length[i]
    r = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, length], [0.0, 0.0, 1.0]])
    wz = zb - zb[:, :, ch.p_rows] @ y2[:, :kd]
    series = (e0 @ y2)[:, :kd]  # P^T (Zb - Zb P E^-1 P^T Zb), without cancellation
    wz[:, ch.p_rows, :] = series
    wz[:, :, ch.p_rows] = np.swapaxes(series, -1, -2)
    cross = (b0 @ y2) @ r
    z = a0 - b0 @ y1 - cross - np.swapaxes(cross, -1, -2) + r.T @ wz @ r
    z = 0.5 * (z + np.swapaxes(z, -1, -2))
    return z, y1, y2, e_hat


def _turned(z: np.ndarray, c: np.ndarray, sn: np.ndarray) -> np.ndarray:
    """Z (m, 3, 3) turned into the frame of the link before, T^T Z T, by the joint angle of
    cos ``c`` and sin ``sn`` (m,)."""
    m = z.shape[0]
    t = np.zeros((m, 3, 3))
    t[:, 0, 0] = c
    t[:, 0, 1] = sn
    t[:, 1, 0] = -sn
    t[:, 1, 1] = c
    t[:, 2, 2] = 1.0
    w = np.swapaxes(t, -1, -2) @ z @ t
    return 0.5 * (w + np.swapaxes(w, -1, -2))


def chain_modes(
    ch: Chain, stages: list[Stage], rank: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mode vectors at simple roots by back substitution through the stages of :func:`factor`.

    Formulation: docs/FORMULATION.md (L.5).

    At a root one pivot is singular (the last one, unless a part of the chain resonates on
    its own): the most singular pivot relative to its size (``rank`` 0; 1 the next, and so
    on, for a second opinion) starts the vector (its null vector; everything inside it at
    rest), and the stages outside it follow from their
    starts, v_i = -(Y1 + Y2 R) X_i, through the joints (an elastic joint's rotation from its
    condensation).

    Returns
    -------
    local : ndarray, shape (m, n, 6)
        Each member's (U0, V0, Psi0, UL, VL, PsiL) in its frame, SI, unit overall size.
    q : ndarray, shape (m, N)
        The same on the chain's DOFs (the order of :func:`analytic.dynamic_stiffness.dofs.dof_map`),
        with the same factor.
    """
    n = ch.n
    m = stages[0].e_hat.shape[0]
    kd = ch.d_local.size
    rows = np.arange(m)
    # how singular each pivot is
    rel = np.full((m, 2 * n), np.inf)  # column 2 i: stage i; 2 i + 1: the joint before link i
    vecs = []
    for i, st in enumerate(stages):
        lam, vec = np.linalg.eigh(st.e_hat)
        k = np.argmin(np.abs(lam), axis=1)
        rel[:, 2 * i] = np.abs(lam[rows, k]) / np.abs(lam).max(axis=1)
        vecs.append(vec[rows, :, k] * st.scale[None, :])
        if st.joint_pivot is not None:
            kj = ch.shoulder_k if i == 0 else ch.joint_k[i - 1]
            # relative to the spring and the link's own static rotational stiffness: Z's
            # entry itself may be a difference of far larger terms
            ref = kj + ch.d_scale[i, -1]
            rel[:, 2 * i + 1] = np.abs(st.joint_pivot) / ref
    start = np.argsort(rel, axis=1)[:, rank]
    dof_parts: list[np.ndarray] = []
    cos, sin = ch.cos, ch.sin
    local = np.zeros((m, n, 6))
    x = np.zeros((m, 3))
    for i, st in enumerate(stages):
        if i > 0:
            # through the joint before link i: X' = T Y_end of link i - 1
            c, sn = cos[i - 1], sin[i - 1]
            y_end = local[:, i - 1, 3:6]
            x = np.stack(
                [
                    c * y_end[:, 0] + sn * y_end[:, 1],
                    -sn * y_end[:, 0] + c * y_end[:, 1],
                    y_end[:, 2],
                ],
                axis=1,
            )
        if st.joint_pivot is not None:
            piv = np.where(st.joint_pivot != 0.0, st.joint_pivot, 1.0)
            delta = np.where(
                st.joint_pivot != 0.0, -np.einsum("mk,mk->m", st.joint_z, x) / piv, 0.0
            )
            here = start == 2 * i + 1
            delta = np.where(here, 1.0, delta)
            x = np.where(here[:, None], 0.0, x)
            x = x + delta[:, None] * np.array([0.0, 0.0, 1.0])[None, :]
            # the joint's DOF comes after the previous link's (the shoulder's first)
            dof_parts.append(delta[:, None])
        here = start == 2 * i
        if st.y1 is None:
            v = np.where(here[:, None], vecs[i], 0.0)
        else:
            length = ch.length[i]
            r = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, length], [0.0, 0.0, 1.0]])
            v = -(st.y1 @ x[:, :, None] + st.y2 @ (r @ x[:, :, None]))[:, :, 0]
            v = np.where(here[:, None], vecs[i], v)
        x = np.where(here[:, None], 0.0, x)
        d = v[:, :kd]
        dof_parts.append(d)
        end = x + np.stack([np.zeros(m), ch.length[i] * x[:, 2], np.zeros(m)], axis=1)
        end[:, ch.p_rows] += d
        local[:, i, 0:3] = x
        local[:, i, 3:6] = end
    size = np.abs(local).max(axis=(1, 2), keepdims=True)
    size = np.where(size > 0, size, 1.0)
    q = np.concatenate(dof_parts, axis=1)
    return local / size, q / size[:, :, 0]
