"""Exact harmonic solutions of one link: a numerically bounded basis of the member's fields.

For a link vibrating at circular frequency omega, every solution of the field equations of
``docs/FORMULATION.md`` is a combination of six basis functions (two axial, four bending).
:func:`member_states` evaluates the six *states* (U, V, Psi, N, T, M) of each basis function at
given abscissae, vectorised over frequencies and stations. Both exact methods (the paper's
characteristic matrix and the dynamic stiffness) and the mode shapes are built on it.

The basis is chosen so that it stays bounded and well separated at any frequency:

- *axial*: the unit-initial-value pair cos(kappa xi), sin(kappa xi)/kappa (kappa = omega L / c,
  xi = x / L), entire in omega; for the inextensible theory the rigid translation U = const with
  its inertial axial force, and the reaction N = const.
- *bending, high regime* (growth exponent z1 = sqrt(|mu_+|) L > TAU): closed forms, with the
  hyperbolic pair written as exponentials decaying from each end, e^{-s x} and e^{-s (L - x)},
  instead of cosh/sinh, and trigonometric pairs for the oscillating roots (both pairs are
  trigonometric above the Timoshenko cut-off). Each column is scaled to unit size.
- *bending, low regime* (z1 <= TAU: low frequency, or near the Timoshenko cut-off where one pair
  degenerates to 1 and x): the columns of the transfer matrix expm(A x) of the first-order system,
  i.e. unit initial states at x = 0; their growth is at most about e^TAU, and the matrix
  exponential is balanced so its norm stays of the order of the wavenumber.

The basis changes only where z1 crosses TAU (:func:`regime_breakpoints`); within a regime it is
continuous in omega with a basis-change determinant of constant sign, so a determinant built
from it changes sign only at its roots or at a breakpoint.

State ordering everywhere: index 0..5 = U, V, Psi, N, T, M (SI: m, m, rad, N, N, N m); basis
ordering: 0, 1 axial; 2..5 bending.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analytic.member.constants import PSI, M, Member, MemberTable, N, T, U, V, member, member_table
from analytic.member.wavenumbers import regime_of
from analytic.request import check_omega
from flexmodes.formulas import bending_wavenumbers
from flexmodes.model import Link

# --------------------------------------------------------------------------------------------
# Wavenumbers
# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# Many members at once
# --------------------------------------------------------------------------------------------


_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152


def expm_batch(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack of small matrices, shape (P, k, k).

    Pade(13) with scaling and squaring (Higham, SIAM J. Matrix Anal. Appl. 26 (2005) 1179),
    each matrix scaled by its own power of two: what :func:`scipy.linalg.expm` does, in a few
    numpy calls for the whole stack.
    """
    if a.shape[0] == 0:
        return a.copy()
    k = a.shape[-1]
    norm = np.abs(a).sum(axis=-2).max(axis=-1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / _THETA13))).astype(int)
    x = a * np.ldexp(1.0, -s)[:, None, None]
    b = _PADE13
    x2 = x @ x
    x4 = x2 @ x2
    x6 = x4 @ x2
    u = x @ (x6 @ (b[13] * x6 + b[11] * x4 + b[9] * x2) + b[7] * x6 + b[5] * x4 + b[3] * x2)
    u = u + b[1] * x
    v = x6 @ (b[12] * x6 + b[10] * x4 + b[8] * x2) + b[6] * x6 + b[4] * x4 + b[2] * x2
    v[..., np.arange(k), np.arange(k)] += b[0]
    r = np.linalg.solve(v - u, v + u)
    top = int(s.max())
    for step in range(top):
        if np.all(step < s):
            r = r @ r
        else:
            r = np.where((step < s)[:, None, None], r @ r, r)
    return r


def _low_transfer(w2, L, EI, rhoS, rhoI, kGS, mu_minus, xi, inertial=True):
    """Low-regime transfer matrices of the reference-scaled bending states and their inertial
    parts, at xi = x / L.

    Formulation: docs/FORMULATION.md (B.7, F.2, F.3).

    On y = (V / L, Psi, T / F, M / (F L)) the field equations read dy/dxi = (A0 + A1) y with
    the static, nilpotent A0 (entries 1, sigma, 1, -1) and the inertia A1 (-Omega^2 on T from
    V, -r_I on M from Psi; Omega^2 = omega^2 rho S L^4 / (E I), r_I = omega^2 rho I L^2 /
    (E I), sigma = E I / (k G S L^2)). Phi = expm((A0 + A1) xi) is taken, with its inertial
    part Delta = Phi - expm(A0 xi), from Van Loan's block exponential
    expm([[A0 + A1, A1 / beta], [0, A0]] xi) = [[Phi, Delta / beta], [0, Phi0]], so that Delta
    keeps its relative precision however small it is; both balanced by the diagonal
    similarity diag(1, z, z^3, z^2), z = max(1, sqrt(|mu_-|) L), which keeps the matrix norm of
    the order of the wavenumber.

    Without ``inertial`` only Phi is taken, from the 4x4 exponential (a quarter of the work;
    delta is then None).

    Parameters
    ----------
    w2, L, EI, rhoS, rhoI, kGS, mu_minus : ndarray, shape (P,)
    xi : ndarray, shape (P, p)
    inertial : bool

    Returns
    -------
    phi, delta : ndarray, shape (P, p, 4, 4)
    """
    sigma = EI / (kGS * L**2)  # 0 for Euler-Bernoulli (kGS = inf)
    big = w2 * rhoS * L**4 / EI
    rot = w2 * rhoI * L**2 / EI
    z = np.maximum(np.sqrt(np.abs(mu_minus)) * L, 1.0)
    tv = big / z**3  # balanced inertia entries
    mp = rot / z
    beta = np.maximum(np.maximum(tv, mp), np.finfo(float).tiny)
    count, p = xi.shape
    d = np.stack([np.ones_like(z), z, z**3, z**2], axis=1)[:, None]  # y = d w
    scale = d[..., :, None] / d[..., None, :]
    if not inertial:
        a = np.zeros((count, 4, 4), dtype=np.result_type(tv, mp, sigma))
        a[:, 0, 1] = z
        a[:, 0, 2] = sigma * z**3
        a[:, 1, 3] = z
        a[:, 3, 2] = -z
        a[:, 2, 0] = -tv
        a[:, 3, 1] = -mp
        block = expm_batch((a[:, None] * xi[:, :, None, None]).reshape(count * p, 4, 4))
        return block.reshape(count, p, 4, 4) * scale, None
    a = np.zeros((count, 8, 8))
    for off in (0, 4):
        a[:, off + 0, off + 1] = z
        a[:, off + 0, off + 2] = sigma * z**3
        a[:, off + 1, off + 3] = z
        a[:, off + 3, off + 2] = -z
    a[:, 2, 0] = -tv
    a[:, 3, 1] = -mp
    a[:, 2, 4] = -tv / beta
    a[:, 3, 5] = -mp / beta
    block = expm_batch((a[:, None] * xi[:, :, None, None]).reshape(count * p, 8, 8))
    block = block.reshape(count, p, 8, 8)
    phi = block[..., 0:4, 0:4] * scale
    delta = block[..., 0:4, 4:8] * (scale * beta[:, None, None, None])
    return phi, delta


def _pair_closed(inert, EI, L, ref, mu, g, x):
    """Closed-form pair of root mu at abscissae x (P, p), shape (P, p, 4, 2), rows V, Psi, T,
    M: e^{-s x} and e^{-s (L - x)} for mu > 0, cos(k x) and sin(k x) for mu <= 0, each column
    scaled so that its largest reference-scaled state amplitude is 1. NaN or inf where mu = 0
    (never used there).

    Formulation: docs/FORMULATION.md (B.5, F.8).
    """
    # sqrt(mu) or sqrt(-mu): sqrt(|mu|) for real mu, the decaying root for complex moduli
    expo = (np.real(mu) > 0)[:, None]
    r = np.sqrt(np.where(expo[:, 0], mu, -mu))[:, None]
    rx = r * x
    e_a = np.where(expo, np.exp(-rx), np.cos(rx))
    e_b = np.where(expo, np.exp(-r * (L[:, None] - x)), np.sin(rx))
    gr = (g[:, None]) / r
    ir = (inert[:, None]) / r
    eg = (EI * g)[:, None]
    # expo: V = e_a, Psi = -(g/s) e_a, T = (w2 rhoS/s) e_a, M = EI g e_a; V = e_b, Psi = (g/s)
    # e_b, ...; trig: V = cos, Psi = (g/k) sin, T = -(w2 rhoS/k) sin, M = EI g cos; V = sin, ...
    sgn = np.where(expo, 1.0, -1.0)
    out = np.stack(
        [
            np.stack([e_a, e_b], -1),
            np.stack(
                [np.where(expo, -gr * e_a, gr * e_b), np.where(expo, gr * e_b, -gr * e_a)], -1
            ),
            np.stack(
                [sgn * ir * np.where(expo, e_a, e_b), -sgn * ir * np.where(expo, e_b, e_a)], -1
            ),
            np.stack([eg * e_a, eg * e_b], -1),
        ],
        axis=-2,
    )
    amp = np.stack(
        [np.ones_like(np.abs(g)), np.abs(g / r[:, 0]), np.abs(inert / r[:, 0]), np.abs(EI * g)], 1
    )
    scale = 1.0 / (amp / np.abs(ref)).max(axis=1)
    return out * scale[:, None, None, None]


def _pair_entire(inert, EI, ref, mu, g, x):
    """The pair of root mu in entire, rotation-normalised form at x (P, p), (P, p, 4, 2).

    Formulation: docs/FORMULATION.md (B.6).

    With C = cosh(sqrt(mu) x) and S = sinh(sqrt(mu) x) / sqrt(mu) (cos and sin / k for mu < 0),
    both entire in mu: (V, Psi, T, M) = (mu S / g, C, -omega^2 rho S C / g, E I mu S) and
    (C / g, S, -omega^2 rho S S / g, E I C), g = mu + q > 0. At the cut-off (mu = 0) they are
    the degenerate pair (0, 1, -k G S, 0) and (1/q, x, -k G S x, E I).
    """
    r = np.sqrt(np.abs(mu))[:, None]
    z = r * x
    pos = (mu >= 0)[:, None]
    c = np.where(pos, np.cosh(z), np.cos(z))
    sinhc = np.where(z > 0, np.sinh(z) / np.where(z > 0, z, 1.0), 1.0)
    s = x * np.where(pos, sinhc, np.sinc(z / math.pi))
    mm, gg, ii, ei = mu[:, None], g[:, None], inert[:, None], EI[:, None]
    out = np.stack(
        [
            np.stack([mm * s / gg, c / gg], -1),
            np.stack([c, s], -1),
            np.stack([-ii * c / gg, -ii * s / gg], -1),
            np.stack([ei * mm * s, ei * c], -1),
        ],
        axis=-2,
    )
    zero, one = np.zeros_like(g), np.ones_like(g)
    amp0 = np.stack([zero, one, inert / g, zero], 1)
    amp1 = np.stack([1.0 / g, zero, zero, EI * one], 1)
    scale = np.stack([1.0 / (amp0 / ref).max(1), 1.0 / (amp1 / ref).max(1)], 1)
    return out * scale[:, None, None, :]


def _pair_closed_ends(inert, EI, L, ref, mu, g):
    """:func:`_pair_closed` at the two ends x = (0, L), shape (P, 2, 4, 2), without the
    general abscissae: e^{-s x}, e^{-s (L - x)} are (1, E) and (E, 1) with E = e^{-s L};
    cos and sin are (1, C) and (0, S).

    Formulation: docs/FORMULATION.md (B.5).
    """
    r = np.sqrt(np.abs(mu))
    expo = mu > 0
    rl = r * L
    big = np.exp(-rl)
    e_a = np.empty((mu.size, 2))
    e_b = np.empty((mu.size, 2))
    e_a[:, 0] = 1.0
    e_a[:, 1] = np.where(expo, big, np.cos(rl))
    e_b[:, 0] = np.where(expo, big, 0.0)
    e_b[:, 1] = np.where(expo, 1.0, np.sin(rl))
    gr = (g / r)[:, None]
    ir = (inert / r)[:, None]
    ex = expo[:, None]
    out = np.empty((mu.size, 2, 4, 2))
    out[:, :, 0, 0] = e_a
    out[:, :, 0, 1] = e_b
    out[:, :, 1, 0] = np.where(ex, -gr * e_a, gr * e_b)
    out[:, :, 1, 1] = np.where(ex, gr * e_b, -gr * e_a)
    out[:, :, 2, 0] = np.where(ex, ir * e_a, -ir * e_b)
    out[:, :, 2, 1] = np.where(ex, -ir * e_b, ir * e_a)
    eg = (EI * g)[:, None]
    out[:, :, 3, 0] = eg * e_a
    out[:, :, 3, 1] = eg * e_b
    amp = np.abs(np.stack([np.ones_like(g), g / r, inert / r, EI * g], axis=1))
    scale = 1.0 / (amp / ref).max(axis=1)
    return out * scale[:, None, None, None]


@dataclass(frozen=True)
class EndBending:
    """The bending basis of several members at both ends (:func:`end_bending`).

    Attributes
    ----------
    states : ndarray, shape (m * n, 2, 4, 4)
        ``states[i * n + k, e, s, b]``: bending state s (V, Psi, T, M, SI) at end e (0: x = 0,
        1: x = L) of bending basis function b (columns 2..5 of :func:`basis_states`) of member
        k at omega[i].
    low : ndarray of int, shape (q,)
        The flat (frequency, member) pairs in the low regime.
    delta : ndarray, shape (q, 4, 4)
        Their inertial parts Phi - Phi0 at x = L (see :class:`BasisStates`).
    mu_plus, mu_minus, g_plus, g_minus : ndarray, shape (m, n)
    regime : ndarray of int, shape (m, n)
    """

    states: np.ndarray
    low: np.ndarray
    delta: np.ndarray
    mu_plus: np.ndarray
    mu_minus: np.ndarray
    g_plus: np.ndarray
    g_minus: np.ndarray
    regime: np.ndarray


def end_bending(table: MemberTable, omega: np.ndarray) -> EndBending:
    """The bending columns of :func:`basis_states` at both ends, and the low-regime inertial
    parts, in fewer numpy calls than the general kernel (the hot path of the
    dynamic-stiffness solver; the same closed forms and transfer matrices, so the same
    numbers to rounding).

    Parameters
    ----------
    table : MemberTable
    omega : ndarray, shape (m,)
        rad/s, >= 0.
    """
    omega = np.asarray(omega, dtype=float)
    m, n = omega.size, table.n
    big = m * n
    w2m = np.multiply.outer(omega * omega, np.ones(n))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        mu_p, mu_m, g_p, g_m = bending_wavenumbers(
            w2m, table.EI, table.rhoS, table.rhoI, table.kGS, table.timoshenko
        )
        mu_p, mu_m = np.broadcast_to(mu_p, (m, n)), np.broadcast_to(mu_m, (m, n))
        g_p, g_m = np.broadcast_to(g_p, (m, n)), np.broadcast_to(g_m, (m, n))
        which = regime_of(mu_p, mu_m, table.L)
        flat = which.reshape(big)
        member_of = np.tile(np.arange(n), m)
        w2 = w2m.reshape(big)
        out = np.empty((big, 2, 4, 4))
        high = np.flatnonzero(flat >= 1)
        two = np.flatnonzero(flat == 2)
        one = np.flatnonzero(flat == 1)
        low = np.flatnonzero(flat == 0)
        # the closed-form pairs: mu_- of every high pair and mu_+ of the regime-2 ones, one call
        rows = np.concatenate([high, two])
        if rows.size:
            k = member_of[rows]
            mu = np.concatenate([mu_m.reshape(big)[high], mu_p.reshape(big)[two]])
            g = np.concatenate([g_m.reshape(big)[high], g_p.reshape(big)[two]])
            pair = _pair_closed_ends(
                w2[rows] * table.rhoS[k], table.EI[k], table.L[k], table.refs[k], mu, g
            )
            out[high, :, :, 2:4] = pair[: high.size]
            out[two, :, :, 0:2] = pair[high.size :]
        if one.size:
            k = member_of[one]
            xx = np.stack([np.zeros(one.size), table.L[k]], axis=1)
            out[one, :, :, 0:2] = _pair_entire(
                w2[one] * table.rhoS[k],
                table.EI[k],
                table.refs[k],
                mu_p.reshape(big)[one],
                g_p.reshape(big)[one],
                xx,
            )
        delta = np.zeros((0, 4, 4))
        if low.size:
            k = member_of[low]
            phi, delta = _low_transfer(
                w2[low],
                table.L[k],
                table.EI[k],
                table.rhoS[k],
                table.rhoI[k],
                table.kGS[k],
                mu_m.reshape(big)[low],
                np.ones((low.size, 1)),
            )
            rows_si = table.refs[k][:, :, None]
            out[low, 0] = np.eye(4)[None] * rows_si
            out[low, 1] = phi[:, 0] * rows_si
            delta = delta[:, 0]
    return EndBending(
        states=out,
        low=low,
        delta=delta,
        mu_plus=mu_p,
        mu_minus=mu_m,
        g_plus=g_p,
        g_minus=g_m,
        regime=which,
    )


@dataclass(frozen=True)
class BasisStates:
    """The basis of several members at a batch of frequencies (see :func:`basis_states`).

    Attributes
    ----------
    states : ndarray, shape (m, n, p, 6, 6)
        ``states[i, k, j, s, b]``: state s (U, V, Psi, N, T, M, SI) at abscissa j of basis
        function b of member k at omega[i].
    mu_plus, mu_minus, g_plus, g_minus : ndarray, shape (m, n)
        The wavenumbers (:class:`Wavenumbers`) of every (frequency, member).
    regime : ndarray of int, shape (m, n)
        The bending basis used (:func:`regime`).
    delta : ndarray, shape (m, n, p, 4, 4), or None
        For the low-regime (0) pairs, the inertial part Phi - Phi0 of the transfer matrix of
        the reference-scaled bending states (V / L, Psi, T / F, M / (F L)) (see
        :func:`_low_transfer`); zero elsewhere. Only when asked for.
    """

    states: np.ndarray
    mu_plus: np.ndarray
    mu_minus: np.ndarray
    g_plus: np.ndarray
    g_minus: np.ndarray
    regime: np.ndarray
    delta: np.ndarray | None


def basis_states(
    table: MemberTable,
    omega: np.ndarray,
    x: np.ndarray | None = None,
    *,
    basis: np.ndarray | int | None = None,
    inertial: bool = False,
) -> BasisStates:
    """States of the six basis functions of every member, at every frequency, in one pass.

    Formulation: docs/FORMULATION.md (B.3, F.1, F.4, F.9, F.11).

    The kernel behind :func:`member_states` and both exact methods: every (frequency, member)
    pair is evaluated at once, each bending regime in a few numpy calls over all the pairs
    that use it.

    Parameters
    ----------
    table : MemberTable
    omega : ndarray, shape (m,)
        Circular frequencies, rad/s, finite and >= 0 (not checked here).
    x : ndarray, shape (n, p), optional
        Abscissae of each member, m, in [0, L]; by default the two ends (0, L) (p = 2), where
        the low-regime transfer matrix is the identity at x = 0.
    basis : int or ndarray of int, shape (m, n), optional
        Force the bending basis of each pair (see :func:`regime`).
    inertial : bool
        Also return the inertial parts ``delta`` of the low-regime transfer matrices.

    Returns
    -------
    BasisStates
    """
    omega = np.asarray(omega, dtype=float)
    if table.distinct is not None and basis is None:
        sub, index = table.distinct
        first = np.unique(index, return_index=True)[1]
        xs = None if x is None else np.asarray(x, dtype=float).reshape(table.n, -1)
        # identical members at identical abscissae share their evaluation
        if xs is None or np.array_equal(xs, xs[first][index]):
            part = basis_states(sub, omega, None if xs is None else xs[first], inertial=inertial)
            return BasisStates(
                states=part.states[:, index],
                mu_plus=part.mu_plus[:, index],
                mu_minus=part.mu_minus[:, index],
                g_plus=part.g_plus[:, index],
                g_minus=part.g_minus[:, index],
                regime=part.regime[:, index],
                delta=None if part.delta is None else part.delta[:, index],
            )
    m, n = omega.size, table.n
    ends = x is None
    w2m = np.broadcast_to((omega**2)[:, None], (m, n))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        mu_p, mu_m, g_p, g_m = bending_wavenumbers(
            w2m, table.EI, table.rhoS, table.rhoI, table.kGS, table.timoshenko
        )
        mu_p, mu_m = np.broadcast_to(mu_p, (m, n)), np.broadcast_to(mu_m, (m, n))
        g_p, g_m = np.broadcast_to(g_p, (m, n)), np.broadcast_to(g_m, (m, n))
        which = regime_of(mu_p, mu_m, table.L) if basis is None else basis
        # complex moduli (a structural loss factor): a complex basis; the entire pair of the
        # hybrid regime is real-only, so those pairs take the transfer matrix instead
        dtype = np.result_type(table.EI, table.ES, table.kGS, float)
        if dtype.kind == "c" and basis is None:
            which = np.where(which == 1, 0, which)
        which = np.broadcast_to(np.asarray(which, dtype=int), (m, n))
        if ends:
            xs = np.stack([np.zeros(n), table.L], axis=1)
        else:
            xs = np.asarray(x, dtype=float).reshape(n, -1)
        p = xs.shape[1]
        # flat (frequency, member) pairs
        big = m * n
        w2 = w2m.reshape(big)

        def rep(a: np.ndarray) -> np.ndarray:
            return np.broadcast_to(a, (m, *a.shape)).reshape(big, *a.shape[1:])

        L, EI, rhoS = rep(table.L), rep(table.EI), rep(table.rhoS)
        ref = rep(table.refs)
        xx = rep(xs)
        inert = w2 * rhoS
        flat = which.reshape(big)
        out = np.zeros((big, p, 6, 6), dtype=dtype)
        # axial
        f = EI / L**2
        if table.axially_rigid:
            # U = L (a rigid translation) carries the inertial force N' = omega^2 rho S U;
            # the second column is the reaction N = F (no strain: inextensible)
            out[:, :, U, 0] = L[:, None]
            out[:, :, N, 0] = -(inert * L)[:, None] * xx
            out[:, :, N, 1] = f[:, None]
        else:
            es = rep(table.ES)
            kappa = (np.sqrt(w2) * L / rep(table.wave_speed))[:, None]
            xi = xx / L[:, None]
            arg = kappa * xi
            cos = np.cos(arg)
            out[:, :, U, 0] = L[:, None] * cos
            out[:, :, N, 0] = -(es[:, None] * kappa) * np.sin(arg)
            # sin(kappa xi) / kappa, finite at kappa = 0 (np.sinc(t) = sin(pi t) / (pi t))
            out[:, :, U, 1] = (f * L / es)[:, None] * xi * np.sinc(arg / math.pi)
            out[:, :, N, 1] = f[:, None] * cos
        # bending
        bend = np.zeros((big, p, 4, 4), dtype=dtype)
        labels = np.unique(flat)
        mu_pf, mu_mf = mu_p.reshape(big), mu_m.reshape(big)
        g_pf, g_mf = g_p.reshape(big), g_m.reshape(big)
        high = flat >= 1
        if np.any(high):
            idx = np.flatnonzero(high) if not np.all(high) else slice(None)
            bend[idx, :, :, 2:4] = _pair_closed(
                inert[idx], EI[idx], L[idx], ref[idx], mu_mf[idx], g_mf[idx], xx[idx]
            )
        if 2 in labels:
            idx = np.flatnonzero(flat == 2)
            bend[idx, :, :, 0:2] = _pair_closed(
                inert[idx], EI[idx], L[idx], ref[idx], mu_pf[idx], g_pf[idx], xx[idx]
            )
        if 1 in labels:
            idx = np.flatnonzero(flat == 1)
            bend[idx, :, :, 0:2] = _pair_entire(
                inert[idx], EI[idx], ref[idx], mu_pf[idx], g_pf[idx], xx[idx]
            )
        delta = np.zeros((big, p, 4, 4)) if inertial else None
        if 0 in labels:
            idx = np.flatnonzero(flat == 0)
            xi = xx[idx] / L[idx, None]
            if ends:
                xi = xi[:, 1:]
            phi, dl = _low_transfer(
                w2[idx],
                L[idx],
                EI[idx],
                rhoS[idx],
                rep(table.rhoI)[idx],
                rep(table.kGS)[idx],
                mu_mf[idx],
                xi,
                inertial,
            )
            # columns are unit reference-scaled initial states; rows back to SI
            rows = ref[idx][:, None, :, None]
            if ends:
                bend[idx, 0] = np.eye(4) * rows[:, 0]
                bend[idx, 1] = phi[:, 0] * rows[:, 0]
                if inertial:
                    delta[idx, 1] = dl[:, 0]
            else:
                bend[idx] = phi * rows
                if inertial:
                    delta[idx] = dl
        out[:, :, V : PSI + 1, 2:6] = bend[:, :, 0:2]
        out[:, :, T : M + 1, 2:6] = bend[:, :, 2:4]
    return BasisStates(
        states=out.reshape(m, n, p, 6, 6),
        mu_plus=mu_p,
        mu_minus=mu_m,
        g_plus=g_p,
        g_minus=g_m,
        regime=which,
        delta=None if delta is None else delta.reshape(m, n, p, 4, 4),
    )


def end_states(
    table: MemberTable, omega: np.ndarray, *, basis: np.ndarray | int | None = None
) -> np.ndarray:
    """States of the six basis functions of every member at both ends.

    Parameters
    ----------
    table : MemberTable
    omega : ndarray, shape (m,)
        Circular frequencies, rad/s, >= 0.
    basis : int or ndarray of int, shape (m, n), optional
        Force the bending basis of each pair (see :func:`regime`).

    Returns
    -------
    ndarray, shape (m, n, 2, 6, 6)
        ``out[i, k, e, s, b]``: state s (U, V, Psi, N, T, M, SI) at end e (0: x = 0, 1: x = L)
        of basis function b of member k at omega[i]; the same as :func:`member_states` at
        [0, L_k].
    """
    return basis_states(table, check_omega(omega), basis=basis).states


def member_states(
    link_or_member: Link | Member,
    theory: str | None,
    omega,
    x,
    *,
    basis: int | None = None,
) -> np.ndarray:
    """States of the six basis functions of one link.

    Parameters
    ----------
    link_or_member : Link or Member
        The link (with ``theory``), or its :class:`Member` constants (``theory`` ignored).
    theory : str or None
    omega : float or array_like, shape (m,)
        Circular frequencies, rad/s, >= 0.
    x : float or array_like, shape (p,)
        Abscissae on the link, m, in [0, L].
    basis : {0, 1, 2}, optional
        Force one bending basis (see :func:`regime`) at every frequency instead of the one
        the regime calls for; for checking that the bases agree where they meet.

    Returns
    -------
    ndarray, shape (m, p, 6, 6)
        ``out[i, j, s, b]``: state s (U, V, Psi, N, T, M in SI units) at x[j] of basis function
        b at omega[i].
    """
    mem = link_or_member if isinstance(link_or_member, Member) else member(link_or_member, theory)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if np.any(omega < 0) or not np.all(np.isfinite(omega)):
        raise ValueError("omega must be finite and >= 0")
    x = np.atleast_1d(np.asarray(x, dtype=float))
    table = member_table([mem], None)
    forced = None if basis is None else int(basis)
    return basis_states(table, omega, x[None, :], basis=forced).states[:, 0]
