"""The members of the dynamic-stiffness method: their exact stiffness, counts and poles.

The member basis is that of :mod:`analytic.member.basis` (its kernel
:func:`analytic.member.basis.basis_states`, all members and frequencies at once); this module turns
its end states into what the dynamic-stiffness method needs: each member's stiffness on its
deformation coordinates (without cancellation in the low regime, from the kernel's inertial
parts of the transfer matrices), its clamped-clamped counts, whether it is near a pole, and
its end matrices in bordered form. The axial block of the dynamic stiffness is taken in its
closed form E S kappa / L [[cot kappa, -csc kappa], [-csc kappa, cot kappa]], which is what the
axial basis gives.

Local end vectors everywhere: displacements d = (U0, V0, Psi0, UL, VL, PsiL) and end forces
on the member f = (-N(0), -T(0), -M(0), N(L), T(L), M(L)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from analytic.dynamic_stiffness.counting import member_counts, off_count_jumps
from analytic.member.basis import basis_states, end_bending
from analytic.member.constants import MemberTable, member_table

__all__ = ["MemberTable", "evaluate_members", "member_table"]

#: Local indices of the axial and bending end displacements within d (and forces within f).
AXIAL = np.array([0, 3])
BENDING = np.array([1, 2, 4, 5])

#: The end forces on the member from the end states: (-T(0), -M(0), T(L), M(L)).
_FORCE_SIGNS = np.array([-1.0, -1.0, 1.0, 1.0])[:, None]


def end_matrices(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End displacement and end force matrices of the basis.

    Formulation: docs/FORMULATION.md (D.1).

    Parameters
    ----------
    states : ndarray, shape (..., 2, 6, 6)
        End states as returned by :func:`~analytic.member.basis.end_states` (or member_states at [0,
        L]).

    Returns
    -------
    D, F : ndarray, shape (..., 6, 6)
        d = D c and f = F c for basis coefficients c, in the order of d and f.
    """
    y0, yl = states[..., 0, :, :], states[..., 1, :, :]
    d = np.concatenate([y0[..., 0:3, :], yl[..., 0:3, :]], axis=-2)
    f = np.concatenate([-y0[..., 3:6, :], yl[..., 3:6, :]], axis=-2)
    return d, f


def _axial_stiffness(table: MemberTable, omega: np.ndarray) -> np.ndarray:
    w = omega[:, None]
    # complex for a complex modulus (a structural loss factor)
    out = np.empty((omega.size, table.n, 2, 2), dtype=np.result_type(table.ES, float))
    if table.axially_rigid:
        half = -0.5 * w**2 * table.rhoS * table.L
        out[..., 0, 0] = half
        out[..., 1, 1] = half
        out[..., 0, 1] = 0.0
        out[..., 1, 0] = 0.0
        return out
    kappa = w * table.L / table.wave_speed
    # kappa cot kappa and kappa csc kappa through sinc: finite at kappa = 0
    inv_sinc = 1.0 / np.sinc(kappa / math.pi)
    stiff = table.ES / table.L
    diag = stiff * np.cos(kappa) * inv_sinc
    off = -stiff * inv_sinc
    out[..., 0, 0] = diag
    out[..., 1, 1] = diag
    out[..., 0, 1] = off
    out[..., 1, 0] = off
    return out


def axial_stiffness(table: MemberTable, omega: np.ndarray) -> np.ndarray:
    """Axial 2x2 dynamic stiffness of every member, shape (m, n, 2, 2), on (U0, UL).

    Formulation: docs/FORMULATION.md (D.3).

    Extensible: E S kappa / L [[cot kappa, -csc kappa], [-csc kappa, cot kappa]] with
    kappa = omega L / c. Inextensible: the rigid axial translation's inertia -omega^2 rho S L
    split equally between the ends, -omega^2 rho S L / 2 * I; it is exact only together with
    the constraint U0 = UL that the assembly imposes (any split gives the same constrained
    matrix), and carries no stiffness: never a penalty.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return _axial_stiffness(table, np.asarray(omega, dtype=float))


def _axial_relative(table: MemberTable, omega: np.ndarray) -> np.ndarray:
    """Axial dynamic stiffness on (U0, e = UL - U0), shape (m, n, 2, 2).

    Formulation: docs/FORMULATION.md (D.3).

    With P = [[1, 0], [1, 1]] (U0, UL from U0, e), P^T K P =
    E S / L [[-2 kappa tan(kappa / 2), -kappa tan(kappa / 2)], [-kappa tan(kappa / 2),
    kappa cot kappa]], in closed form: summing the entries of K instead would cancel E S / L
    down to the rigid translation's inertia omega^2 rho S L and keep only eps (c / (omega L))^2
    of it. Inextensible: e is constrained to 0 and U0 carries -omega^2 rho S L.
    """
    w = omega[:, None]
    out = np.zeros((omega.size, table.n, 2, 2))
    if table.axially_rigid:
        out[..., 0, 0] = -(w**2) * table.rhoS * table.L
        return out
    kappa = w * table.L / table.wave_speed
    stiff = table.ES / table.L
    half = stiff * kappa * np.tan(0.5 * kappa)
    out[..., 0, 0] = -2.0 * half
    out[..., 0, 1] = out[..., 1, 0] = -half
    out[..., 1, 1] = stiff * np.cos(kappa) / np.sinc(kappa / math.pi)
    return out


def _bending_relative_low(
    L: np.ndarray, EI: np.ndarray, kGS: np.ndarray, delta: np.ndarray
) -> np.ndarray:
    """Bending dynamic stiffness on the deformation coordinates (V0, Psi0, b, r), b = VL - V0
    - L Psi0, r = PsiL - Psi0, for low-regime pairs, shape (P, 4, 4), without cancellation,
    from the inertial parts Delta = Phi - Phi0 (P, 4, 4) of their transfer matrices on the
    reference-scaled states (:func:`analytic.member.basis.basis_states` with ``inertial=True``).

    Formulation: docs/FORMULATION.md (D.6).

    On reference-scaled states y = (V / L, Psi, T / F, M / (F L)), xi = x / L, the static
    transfer matrix is the cubic Phi0 = [[R, G], [0, H]] with R = [[1, 1], [0, 1]] (a rigid
    motion), G = [[sigma - 1/6, 1/2], [-1/2, 1]], H = [[1, 0], [-1, 1]] and R^T H = I (the
    equilibrium of a free member). Delta keeps its relative precision however small it is
    (Van Loan's block exponential). With X = (G + Delta12)^{-1} and Phi22 = H + Delta22:

        K_{delta delta} = Phi22 X,            K_{delta d} = Delta21 - Phi22 X Delta11,
        K_{d delta} = R^T Delta22 X,          K_{d d} = R^T (Delta21 - Delta22 X Delta11),

    so the rigid-body block (the member's inertia) comes out of small quantities directly; the
    elastic stiffness sits on (b, r) alone.
    """
    m = L.size
    sigma = EI / (kGS * L**2)  # 0 for Euler-Bernoulli (kGS = inf)
    d11, d12 = delta[:, 0:2, 0:2], delta[:, 0:2, 2:4]
    d21, d22 = delta[:, 2:4, 0:2], delta[:, 2:4, 2:4]
    g = np.zeros((m, 2, 2))
    g[:, 0, 0] = sigma - 1.0 / 6.0
    g[:, 0, 1] = 0.5
    g[:, 1, 0] = -0.5
    g[:, 1, 1] = 1.0
    h = np.array([[1.0, 0.0], [-1.0, 1.0]])
    rt = np.array([[1.0, 0.0], [1.0, 1.0]])
    x = np.linalg.inv(g + d12)  # 2x2, well conditioned (the static flexibility)
    phi22 = h + d22
    k = np.empty((m, 4, 4))
    k[:, 2:4, 2:4] = phi22 @ x
    k[:, 2:4, 0:2] = d21 - phi22 @ x @ d11
    k[:, 0:2, 2:4] = rt @ d22 @ x
    k[:, 0:2, 0:2] = rt @ (d21 - d22 @ x @ d11)
    f = EI / L**2
    one = np.ones_like(L)
    sd = np.stack([L, one, L, one], axis=1)
    sf = np.stack([f, f * L, f, f * L], axis=1)
    k = k * (sf[:, :, None] / sd[:, None, :])
    return 0.5 * (k + np.swapaxes(k, -1, -2))


def _to_relative(k: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Q^T K Q: the bending stiffness on (V0, Psi0, b, r) from the one on (V0, Psi0, VL, PsiL),
    VL = V0 + L Psi0 + b, PsiL = Psi0 + r (for frequencies where no cancellation hurts).

    Formulation: docs/FORMULATION.md (D.6).
    """
    q = np.zeros((length.size, 4, 4))
    q[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
    q[:, 2, 0] = 1.0
    q[:, 2, 1] = length
    q[:, 3, 1] = 1.0
    out = np.swapaxes(q, -1, -2) @ k @ q
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def bending_stiffness_from_states(states: np.ndarray, table: MemberTable) -> np.ndarray:
    """Bending 4x4 dynamic stiffness on (V0, Psi0, VL, PsiL) from end states.

    Formulation: docs/FORMULATION.md (D.2).

    Parameters
    ----------
    states : ndarray, shape (m, n, 2, 6, 6)
    table : MemberTable

    Returns
    -------
    ndarray, shape (m, n, 4, 4), symmetrised.

    Notes
    -----
    K = F D^{-1}, solved (never inverted) on reference-scaled rows: displacements by
    (L, 1, L, 1), forces by (F, F L, F, F L), so that the 4x4 solve is well scaled.
    """
    db = np.concatenate([states[..., 0, 1:3, 2:6], states[..., 1, 1:3, 2:6]], axis=-2)
    fb = np.concatenate([-states[..., 0, 4:6, 2:6], states[..., 1, 4:6, 2:6]], axis=-2)
    sd, sf = table.bending_refs
    return scaled_f_dinv(db, fb, sd, sf)[0]


def scaled_f_dinv(
    db: np.ndarray, fb: np.ndarray, sd: np.ndarray, sf: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """K = F D^{-1} of end force and displacement matrices ``fb``, ``db`` (..., k, k),
    solved (never inverted) on rows scaled by the reference sizes ``sd`` and ``sf`` (..., k)
    of the displacements and forces, so that the small solve is well scaled.

    Formulation: docs/FORMULATION.md (D.2).

    Returns
    -------
    k : ndarray, shape (..., k, k)
        K, symmetrised.
    k_hat_t : ndarray, shape (..., k, k)
        The transpose of K on the scaled rows and columns, F_hat D_hat^{-1} (O(1) entries
        away from a pole), before symmetrisation.
    """
    # K_hat = F_hat D_hat^{-1}  <=>  D_hat^T K_hat^T = F_hat^T
    k_hat_t = np.linalg.solve(
        np.swapaxes(db / sd[..., :, None], -1, -2), np.swapaxes(fb / sf[..., :, None], -1, -2)
    )
    k = np.swapaxes(k_hat_t, -1, -2) * (sf[..., :, None] / sd[..., None, :])
    return 0.5 * (k + np.swapaxes(k, -1, -2)), k_hat_t


def _local_stiffness(table: MemberTable, omega: np.ndarray, states: np.ndarray) -> np.ndarray:
    out = np.zeros((omega.size, table.n, 6, 6), dtype=states.dtype)
    out[..., AXIAL[:, None], AXIAL[None, :]] = _axial_stiffness(table, omega)
    out[..., BENDING[:, None], BENDING[None, :]] = bending_stiffness_from_states(states, table)
    return out


def local_stiffness(
    table: MemberTable, omega: np.ndarray, *, states: np.ndarray | None = None
) -> np.ndarray:
    """6x6 local dynamic stiffness of every member, shape (m, n, 6, 6), f = K d.

    ``states`` (from :func:`~analytic.member.basis.end_states`) may be passed to avoid recomputing
    them.
    """
    omega = np.asarray(omega, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if states is None:
            states = basis_states(table, omega).states
        return _local_stiffness(table, omega, states)


# --------------------------------------------------------------------------------------------
# Clamped-clamped counts and pole proximity
# --------------------------------------------------------------------------------------------

#: A member block (axial or bending) is *near a pole* of its dynamic stiffness when its
#: entries outgrow their pole-free size by more than this factor (:func:`_growth`): K_i then
#: carries a rank-one term of that relative size, whose rounding (eps times the factor)
#: would blur the count and the roots nearby. The solver keeps such a block in bordered form
#: instead (:func:`analytic.dynamic_stiffness.bordered.bordered`). Away from poles the growth
#: measure stays below about 50 (box and stubby links, 1 to 3e6 rad/s, both theories), so at 1e3 a
#: block left in K loses at most about 1e-13 of relative precision.
NEAR_POLE = 1e3


def _growth(k_hat: np.ndarray, z: np.ndarray) -> np.ndarray:
    """How far the bending dynamic stiffness exceeds its pole-free size, shape (P,).

    ``k_hat`` (P, 4, 4) is K on reference-scaled rows and columns (V / L, Psi; T / F,
    M / (F L)); away from poles its entries grow like z^3, z^2, z (V-V, V-Psi, Psi-Psi) with
    the largest wavenumber z = max(1, sqrt(|mu|) L), so the entries of W K_hat W with
    W = diag(z^-3/2, z^-1/2, z^-3/2, z^-1/2) stay O(1)-O(10) there and grow like the inverse
    distance to a pole near one.
    """
    w = np.stack([z**-1.5, z**-0.5, z**-1.5, z**-0.5], axis=1)
    return np.abs(k_hat * w[:, :, None] * w[:, None, :]).max(axis=(1, 2))


def _axial_growth(kappa: np.ndarray) -> np.ndarray:
    """|kappa / sin kappa| / max(1, kappa): the axial counterpart of :func:`_growth`."""
    return 1.0 / np.abs(np.sinc(kappa / math.pi)) / np.maximum(1.0, kappa)


@dataclass(frozen=True)
class MemberEval:
    """Everything about the members at a batch of frequencies (see :func:`evaluate_members`).

    Attributes
    ----------
    counts : ndarray of int, shape (m, n, 2)
        Clamped-clamped counts (axial, bending).
    near : ndarray of bool, shape (m, n, 2)
        Blocks near a pole (:data:`NEAR_POLE`).
    local_rel : ndarray, shape (m, n, 6, 6)
        The member stiffness on its deformation coordinates (U0, V0, Psi0, e, b, r), e = UL
        - U0, b = VL - V0 - L Psi0, r = PsiL - Psi0 (:func:`_axial_relative`,
        :func:`_bending_relative_low`): what the assembly uses.
    d_bending_rel, f_bending_rel : ndarray, shape (m, n, 4, 4)
        The bending end matrices on (V0, Psi0, b, r): d = D c, f = F c for the basis
        coefficients c (the basis of :func:`~analytic.member.basis.end_states`; any basis serves the
        bordered matrices, a change of basis being a congruence of their coefficient block).
    kappa : ndarray, shape (m, n)
        omega L / c of every member (for :meth:`axial_rel`).
    table : MemberTable
    """

    counts: np.ndarray
    near: np.ndarray
    local_rel: np.ndarray
    d_bending_rel: np.ndarray
    f_bending_rel: np.ndarray
    kappa: np.ndarray
    table: MemberTable

    def take(self, idx: np.ndarray) -> MemberEval:
        """The same at the frequencies ``idx`` only."""
        fields = ("counts", "near", "local_rel", "d_bending_rel", "f_bending_rel", "kappa")
        return MemberEval(*(getattr(self, f)[idx] for f in fields), table=self.table)

    def axial_rel(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The axial end matrices of member i on (U0, e), shape (m, 2, 2) each: rows U0 and
        UL - U0 of D, and the conjugate forces f(U0) + f(UL), f(UL) of F, in closed form
        (1 - cos kappa = 2 sin^2(kappa / 2)), for the basis of
        :func:`~analytic.member.basis.end_states`."""
        return _axial_rel(self, i)

    def axial_rel_all(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`axial_rel` of every member at once, shape (m, n, 2, 2) each."""
        return _axial_rel(self, slice(None))


def _axial_rel(members: MemberEval, idx) -> tuple[np.ndarray, np.ndarray]:
    t = members.table
    L, f, es = t.L[idx], t.force_scale[idx], t.ES[idx]
    kappa = members.kappa[:, idx]
    cos, sin = np.cos(kappa), np.sin(kappa)
    one_minus_cos = 2.0 * np.sin(0.5 * kappa) ** 2
    d = np.zeros((*kappa.shape, 2, 2))
    fr = np.zeros((*kappa.shape, 2, 2))
    d[..., 0, 0] = L
    d[..., 1, 0] = -L * one_minus_cos
    d[..., 1, 1] = (f * L / es) * np.sinc(kappa / math.pi)
    fr[..., 0, 0] = fr[..., 1, 0] = -es * kappa * sin
    fr[..., 0, 1] = -f * one_minus_cos
    fr[..., 1, 1] = f * cos
    return d, fr


class Border(NamedTuple):
    """Member blocks of one kind in bordered form, scaled to O(1) entries.

    Formulation: docs/FORMULATION.md (D.8).

    The unknowns c_p are scaled by sqrt(L / E I) and the multipliers l_p by its inverse
    over the reference sizes of the block's end displacements (a fixed congruence), so that
    H_p = alpha^2 sym(D_p^T F_p) and D_p / ref have O(1) entries through the pole.
    """

    #: H_p, shape (m, b, k, k) for b members and blocks of size k (2 axial, 4 bending).
    h: np.ndarray
    #: D_p / ref (rows scaled), shape (m, b, k, k).
    d: np.ndarray
    #: Sign and log |det| of ``d``, shape (m, b) each.
    d_sign: np.ndarray
    d_log: np.ndarray
    #: The block's rows of the member's end vectors (AXIAL or BENDING), shape (k,).
    rows: np.ndarray
    #: Reference sizes of the block's end displacements, shape (b, k).
    ref: np.ndarray
    #: sqrt(L / E I) of each member, shape (b,).
    alpha: np.ndarray

    def coupling(self, gather: np.ndarray) -> np.ndarray:
        """G_p on the scaled unknowns: the block's rows of ``gather`` (..., b, 6, N) (member
        end vectors from the DOFs) divided by ref and alpha, shape (..., b, k, N)."""
        g = gather[..., self.rows, :]
        return g / (self.ref * self.alpha[:, None])[..., None]

    def matrix(self, on: np.ndarray) -> np.ndarray:
        """The middle block [[H_p, D_p^T], [D_p, 0]] of (D.8) where ``on`` (m, b) and the
        decoupled filler [[I, 0], [0, -I]] (inertia (k, k), |det| 1) elsewhere, so that one
        matrix size serves a whole batch; shape (m, b, 2 k, 2 k)."""
        m, b, k = self.h.shape[0], self.h.shape[1], self.rows.size
        on4 = on[:, :, None, None]
        eye = np.eye(k)
        out = np.zeros((m, b, 2 * k, 2 * k))
        out[..., :k, :k] = np.where(on4, self.h, eye)
        out[..., k:, k:] = np.where(on4, 0.0, -eye)
        out[..., k:, :k] = self.d * on4
        out[..., :k, k:] = np.swapaxes(self.d, -1, -2) * on4
        return out


def without_blocks(local: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A copy of members' ``local_rel`` (..., 6, 6) with the blocks of ``mask`` (..., 2:
    axial, bending) set to zero: those kept in bordered form (:class:`Border`) instead."""
    out = local.copy()
    for kind, rows in ((0, AXIAL), (1, BENDING)):
        sub = (..., rows[:, None], rows[None, :])
        out[sub] = np.where(mask[..., kind, None, None], 0.0, out[sub])
    return out


def border(members: MemberEval, idx: np.ndarray, kind: int) -> Border:
    """The :class:`Border` of blocks ``kind`` (0 axial, 1 bending) of the members ``idx``
    (shape (b,) of int) at the frequencies of ``members``.

    Formulation: docs/FORMULATION.md (D.8).

    The axial blocks are taken on the deformation coordinates (U0, e), like the assembly,
    so that no stiffness cancels.
    """
    table = members.table
    idx = np.asarray(idx, dtype=int)
    alpha2 = table.L[idx] / table.EI[idx]
    if kind == 1:
        ref = table.bending_refs[0][idx]
        dp, fp = members.d_bending_rel[:, idx], members.f_bending_rel[:, idx]
        rows = BENDING
    else:
        ref = np.stack([table.L, table.L], axis=1)[idx]
        dp, fp = _axial_rel(members, idx)
        rows = AXIAL
    h = np.swapaxes(dp, -1, -2) @ fp
    h = 0.5 * (h + np.swapaxes(h, -1, -2)) * alpha2[None, :, None, None]
    d = dp / ref[None, :, :, None]
    d_sign, d_log = np.linalg.slogdet(d)
    return Border(h, d, d_sign, d_log, rows, ref, np.sqrt(alpha2))


def evaluate_members(table: MemberTable, omega: np.ndarray) -> MemberEval:
    """Deformation-coordinate dynamic stiffness, clamped-clamped counts, pole proximity and
    bordering matrices of every member at ``omega`` (rad/s, shape (m,)), in one pass over all
    (frequency, distinct member) pairs: the hot path of the solver."""
    omega = np.asarray(omega, dtype=float)
    if table.distinct is not None:
        sub, index = table.distinct
        ev = _evaluate_members(sub, omega)
        fields = ("counts", "near", "local_rel", "d_bending_rel", "f_bending_rel", "kappa")
        return MemberEval(*(getattr(ev, f)[:, index] for f in fields), table=table)
    return _evaluate_members(table, omega)


def _evaluate_members(table: MemberTable, omega: np.ndarray) -> MemberEval:
    m, n = omega.size, table.n
    big = m * n
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        eb = end_bending(table, omega)
        bend = eb.states  # (P, end, V/Psi/T/M, basis)
        low = eb.low
        member_of = np.tile(np.arange(n), m)
        length = table.L[member_of]
        db = bend[:, :, 0:2].reshape(big, 4, 4)  # rows V0, Psi0, VL, PsiL
        fb = bend[:, :, 2:4].reshape(big, 4, 4) * _FORCE_SIGNS  # -T0, -M0, TL, ML
        sd, sf = table.bending_refs
        kb, kbh = scaled_f_dinv(db, fb, sd[member_of], sf[member_of])
        near = np.zeros((m, n, 2), dtype=bool)
        wmax = np.maximum(np.abs(eb.mu_plus), np.abs(eb.mu_minus)).reshape(big)
        zmax = np.maximum(1.0, np.sqrt(wmax) * length)
        near[..., 1] = (_growth(kbh, zmax) > NEAR_POLE).reshape(m, n)
        kappa = omega[:, None] * table.L / table.wave_speed
        if not table.axially_rigid:
            near[..., 0] = _axial_growth(kappa) > NEAR_POLE
        kb_rel = _to_relative(kb, length)
        if low.size:
            delta_low = eb.delta
            k_low = member_of[low]
            lq, eiq, kgq = table.L[k_low], table.EI[k_low], table.kGS[k_low]
            kb_rel[low] = _bending_relative_low(lq, eiq, kgq, delta_low)
        local_rel = np.zeros((m, n, 6, 6))
        local_rel[..., AXIAL[:, None], AXIAL[None, :]] = _axial_relative(table, omega)
        local_rel[..., BENDING[:, None], BENDING[None, :]] = kb_rel.reshape(m, n, 4, 4)
        # bordered blocks on the deformation coordinates: rows V0, Psi0, VL - V0 - L Psi0,
        # PsiL - Psi0 of D, and the conjugate forces Q^T F
        lcol = length[:, None]
        dbr = db.copy()
        dbr[:, 2] = db[:, 2] - db[:, 0] - lcol * db[:, 1]
        dbr[:, 3] = db[:, 3] - db[:, 1]
        fbr = fb.copy()
        fbr[:, 0] = fb[:, 0] + fb[:, 2]
        fbr[:, 1] = fb[:, 1] + lcol * fb[:, 2] + fb[:, 3]
        if low.size:
            # the low-regime basis is the unit initial states: there those rows are Delta's
            # (b: Phi0 row V - R = (0, 0, sigma - 1/6, 1/2); r: (0, 0, -1/2, 1); the force
            # combinations vanish statically), free of the cancellation of the subtraction
            sig = eiq / (kgq * lq**2)
            hat_b = delta_low[:, 0].copy()
            hat_b[:, 2] += sig - 1.0 / 6.0
            hat_b[:, 3] += 0.5
            hat_r = delta_low[:, 1].copy()
            hat_r[:, 2] -= 0.5
            hat_r[:, 3] += 1.0
            # columns are unit reference-scaled initial states, rows back to SI: b = L b_hat,
            # r = r_hat, forces F and F L
            fq = eiq / lq**2
            dbr[low, 2] = hat_b * lq[:, None]
            dbr[low, 3] = hat_r
            fbr[low, 0] = delta_low[:, 2] * fq[:, None]
            fbr[low, 1] = (delta_low[:, 2] + delta_low[:, 3]) * (fq * lq)[:, None]
        counts = member_counts(
            table,
            omega,
            kb.reshape(m, n, 4, 4),
            (eb.mu_plus, eb.mu_minus),
            bending_rel=kb_rel.reshape(m, n, 4, 4),
        )
    return MemberEval(
        counts=counts,
        near=near,
        local_rel=local_rel,
        d_bending_rel=dbr.reshape(m, n, 4, 4),
        f_bending_rel=fbr.reshape(m, n, 4, 4),
        kappa=kappa,
        table=table,
    )


def members_for_count(table: MemberTable, omega, mask) -> tuple[np.ndarray, MemberEval, np.ndarray]:
    """For a count at ``omega`` (m,): the frequencies moved off the member count jumps
    (:func:`off_count_jumps`), the members there and the blocks to border (``mask``, by
    default those near a pole)."""
    omega = off_count_jumps(table, np.asarray(omega, dtype=float))
    mem = evaluate_members(table, omega)
    use = mem.near if mask is None else np.asarray(mask, dtype=bool)
    return omega, mem, use


def block(kind: int) -> tuple[np.ndarray, slice]:
    """Local end-DOF indices and basis columns of block ``kind`` (0 axial, 1 bending)."""
    return (AXIAL, slice(0, 2)) if kind == 0 else (BENDING, slice(2, 6))
