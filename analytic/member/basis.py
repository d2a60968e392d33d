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
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flexmodes.model import Link, check_theory

#: Growth exponent above which the closed-form (decaying-exponential) bending basis is used.
#: e^-TAU = 0.05 keeps the two end-decaying exponentials well separated; below it the balanced
#: matrix exponential grows at most by about e^TAU = 20.
TAU = 3.0
#: Oscillation exponent z2 = sqrt(|mu_-|) L above which, when z1 <= TAU, the trigonometric pair
#: of mu_- is taken in closed form (hybrid regime) rather than through the matrix exponential,
#: whose accuracy degrades like eps * z2^2.
Z2_HYBRID = 6.0

U, V, PSI, N, T, M = range(6)


@dataclass(frozen=True)
class Member:
    """The constants of one link under one theory.

    Attributes
    ----------
    L : float
        Length, m.
    EI, ES, kGS : float
        Bending (N m^2), axial (N) and shear (N) stiffness; kGS is ``inf`` for the
        Euler-Bernoulli theories.
    rhoS, rhoI : float
        Mass per length (kg/m) and rotary inertia per length (kg m); rhoI is 0 for the
        Euler-Bernoulli theories.
    theory : str
    """

    L: float
    EI: float
    ES: float
    kGS: float
    rhoS: float
    rhoI: float
    theory: str

    @property
    def axially_rigid(self) -> bool:
        """True for the inextensible theory."""
        return self.theory == "inextensible"

    @property
    def timoshenko(self) -> bool:
        """True when shear deformation and rotary inertia are modelled."""
        return self.theory == "timoshenko"

    @property
    def force_scale(self) -> float:
        """Reference force F = E I / L^2, N (moments are scaled by F L)."""
        return self.EI / self.L**2

    @property
    def state_scales(self) -> np.ndarray:
        """Reference sizes of (U, V, Psi, N, T, M): (L, L, 1, F, F, F L), shape (6,)."""
        f = self.force_scale
        return np.array([self.L, self.L, 1.0, f, f, f * self.L])

    @property
    def wave_speed(self) -> float:
        """Bar wave speed sqrt(E S / (rho S)), m/s."""
        return math.sqrt(self.ES / self.rhoS)

    @property
    def cutoff_omega(self) -> float:
        """Timoshenko cut-off sqrt(k G S / (rho I)), rad/s (``inf`` for Euler-Bernoulli)."""
        return math.sqrt(self.kGS / self.rhoI) if self.timoshenko else math.inf


def member(link: Link, theory: str) -> Member:
    """The :class:`Member` constants of ``link`` under ``theory``."""
    check_theory(theory)
    tim = theory == "timoshenko"
    return Member(
        L=float(link.length),
        EI=link.EI,
        ES=link.ES,
        kGS=link.kGS if tim else math.inf,
        rhoS=link.rhoS,
        rhoI=link.rhoI if tim else 0.0,
        theory=theory,
    )


# --------------------------------------------------------------------------------------------
# Wavenumbers
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Wavenumbers:
    """Roots mu = s^2 of the bending characteristic equation, for each frequency.

    Attributes
    ----------
    mu_plus, mu_minus : ndarray, shape (m,)
        mu_+ (> 0 below the cut-off, < 0 above) and mu_- (< 0), 1/m^2.
    g_plus, g_minus : ndarray, shape (m,)
        mu_+ + q and mu_- + q with q = omega^2 rho / (k G), computed without cancellation
        (their product is -omega^2 rho S / (E I)); 1/m^2.
    """

    mu_plus: np.ndarray
    mu_minus: np.ndarray
    g_plus: np.ndarray
    g_minus: np.ndarray


def wavenumbers(mem: Member, omega: np.ndarray) -> Wavenumbers:
    """Bending wavenumbers of ``mem`` at circular frequencies ``omega`` (rad/s, shape (m,))."""
    w2 = np.asarray(omega, dtype=float) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        mu_p, mu_m, g_p, g_m = _wavenumbers(w2, mem.EI, mem.rhoS, mem.rhoI, mem.kGS, mem.timoshenko)
    return Wavenumbers(mu_plus=mu_p, mu_minus=mu_m, g_plus=g_p, g_minus=g_m)


def regime_breakpoints(mem: Member) -> np.ndarray:
    """Circular frequencies (rad/s, ascending) where the bending basis switches regime.

    The omega > 0 where sqrt(|mu_+|) L = TAU or sqrt(|mu_-|) L = Z2_HYBRID and :func:`regime`
    changes value: one for Euler-Bernoulli; for Timoshenko up to five.
    """
    if not mem.timoshenko:
        return np.array([(TAU / mem.L) ** 2 * math.sqrt(mem.EI / mem.rhoS)])
    EI, rhoI, rhoS, kGS = mem.EI, mem.rhoI, mem.rhoS, mem.kGS
    a = EI * rhoS / (kGS * rhoI)  # E / (k G)
    A = rhoI * rhoS / kGS
    candidates = []
    # mu = +-m0 solves E I mu^2 + w rho I (1 + a) mu + w (w rho^2 I / kG - rho S) = 0, a
    # quadratic in w = omega^2; keep the roots where the root in question is mu_+ or mu_-
    for z in (TAU, Z2_HYBRID):
        m0 = (z / mem.L) ** 2
        for sign in (1.0, -1.0):
            roots = np.roots([A, sign * rhoI * (1.0 + a) * m0 - rhoS, EI * m0**2])
            candidates += [
                math.sqrt(w.real) for w in roots if abs(w.imag) <= 1e-12 * abs(w) and w.real > 0
            ]
    found = []
    for om in sorted(candidates):
        lo, hi = regime(mem, np.array([om * (1 - 1e-9), om * (1 + 1e-9)]))
        if lo != hi:
            found.append(om)
    return np.array(found)


# --------------------------------------------------------------------------------------------
# Many members at once
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MemberTable:
    """The constants of several members under one theory, as arrays of shape (n,).

    The attributes mirror :class:`Member`: ``L`` (m), ``EI`` (N m^2), ``ES`` (N), ``kGS``
    (N, ``inf`` for the Euler-Bernoulli theories), ``rhoS`` (kg/m), ``rhoI`` (kg m, 0 for the
    Euler-Bernoulli theories); ``theory`` is common to all members.
    """

    L: np.ndarray
    EI: np.ndarray
    ES: np.ndarray
    kGS: np.ndarray
    rhoS: np.ndarray
    rhoI: np.ndarray
    theory: str

    @property
    def n(self) -> int:
        """Number of members."""
        return self.L.size

    @property
    def timoshenko(self) -> bool:
        """Shear deformation and rotary inertia modelled."""
        return self.theory == "timoshenko"

    @property
    def axially_rigid(self) -> bool:
        """Inextensible members."""
        return self.theory == "inextensible"

    @property
    def force_scale(self) -> np.ndarray:
        """F = E I / L^2 of each member, N."""
        return self.EI / self.L**2

    @property
    def wave_speed(self) -> np.ndarray:
        """Bar wave speed sqrt(E S / (rho S)) of each member, m/s."""
        return np.sqrt(self.ES / self.rhoS)

    @property
    def cutoff_omega(self) -> np.ndarray:
        """Timoshenko cut-off sqrt(k G S / (rho I)), rad/s (``inf`` for Euler-Bernoulli)."""
        if not self.timoshenko:
            return np.full(self.n, np.inf)
        return np.sqrt(self.kGS / self.rhoI)

    @cached_property
    def bending_refs(self) -> tuple[np.ndarray, np.ndarray]:
        """Reference sizes of the bending end displacements (L, 1, L, 1) and end forces
        (F, F L, F, F L), shape (n, 4) each."""
        one = np.ones_like(self.L)
        f = self.force_scale
        return (
            np.stack([self.L, one, self.L, one], axis=1),
            np.stack([f, f * self.L, f, f * self.L], axis=1),
        )

    @cached_property
    def refs(self) -> np.ndarray:
        """Reference sizes (L, 1, F, F L) of the bending states (V, Psi, T, M), shape (n, 4)."""
        f = self.force_scale
        return np.stack([self.L, np.ones_like(self.L), f, f * self.L], axis=1)

    @cached_property
    def distinct(self) -> tuple[MemberTable, np.ndarray] | None:
        """The table of the distinct members and each member's row in it, shape (n,) of int,
        or None when all members differ (identical links share their evaluations)."""
        keys = np.stack([self.L, self.EI, self.ES, self.kGS, self.rhoS, self.rhoI], axis=1)
        _, first, index = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        if first.size == self.n:
            return None
        order = np.sort(first)
        index = np.asarray(index).ravel()
        # rows in order of first appearance
        rank = np.empty(first.size, dtype=int)
        rank[np.argsort(first)] = np.arange(first.size)
        sub = MemberTable(
            *(getattr(self, f)[order] for f in ("L", "EI", "ES", "kGS", "rhoS", "rhoI")),
            theory=self.theory,
        )
        return sub, rank[index]

    def member(self, i: int) -> Member:
        """Member i as a :class:`Member`."""
        return Member(
            L=float(self.L[i]),
            EI=float(self.EI[i]),
            ES=float(self.ES[i]),
            kGS=float(self.kGS[i]),
            rhoS=float(self.rhoS[i]),
            rhoI=float(self.rhoI[i]),
            theory=self.theory,
        )


def shear_parameter(table: MemberTable) -> np.ndarray:
    """sigma = E I / (k G S L^2) of each member, shape (n,) (0 for the Euler-Bernoulli
    theories): about (h / L)^2 E / (12 k G) for a section of depth h, so a link far shorter
    than its depth has a huge one (2.6e12 for a 1e-8 m steel link 10 mm deep)."""
    if not table.timoshenko:
        return np.zeros(table.n)
    return table.EI / (table.kGS * table.L**2)


def check_shear(table: MemberTable, limit: float, method: str, remedy: str) -> None:
    """Raise :class:`flexmodes.errors.SolverError` naming the first link whose
    :func:`shear_parameter` exceeds ``limit``, for the exact ``method`` (with ``remedy``)."""
    from flexmodes.errors import SolverError

    sigma = shear_parameter(table)
    over = np.flatnonzero(sigma > limit)
    if over.size:
        i = int(over[0])
        raise SolverError(
            "analytic",
            f"link {i + 1} is so short for its depth that its shear parameter "
            f"E I / (k G S L^2) = {float(sigma[i]):.3g} exceeds {limit:g}, beyond which the "
            f"{method} method cannot state its accuracy; {remedy}",
        )


def exact_cos_sin_deg(angles_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of angles in degrees, exact at multiples of 90 degrees (so that the axial and
    bending motions of a straight or folded chain stay exactly decoupled). Any shape.

    The angles are reduced to (-360, 360) degrees first (``np.fmod`` is exact), so that an
    angle of any size keeps its value modulo a turn: ``np.radians(1e20)`` has lost it.
    """
    reduced = np.fmod(np.asarray(angles_deg, dtype=float), 360.0)
    r = np.mod(reduced, 360.0)
    quarter = np.isin(r, (0.0, 90.0, 180.0, 270.0))
    rad = np.radians(reduced)
    c, s = np.cos(rad), np.sin(rad)
    k = np.where(quarter, r / 90.0, 0.0).astype(int)
    exact_c = np.array([1.0, 0.0, -1.0, 0.0])[k]
    exact_s = np.array([0.0, 1.0, 0.0, -1.0])[k]
    return np.where(quarter, exact_c, c), np.where(quarter, exact_s, s)


def member_table(members: Sequence[Link] | Sequence[Member], theory: str | None) -> MemberTable:
    """The :class:`MemberTable` of ``members``: links under ``theory``, or :class:`Member`
    constants (``theory`` ignored; all must share one theory)."""
    items = [m if isinstance(m, Member) else member(m, theory) for m in members]
    if not items:
        raise ValueError("members: expected at least one link or member, got none")
    theories = {m.theory for m in items}
    if len(theories) != 1:
        raise ValueError(f"members: expected one theory, got {sorted(theories)}")

    def col(name: str) -> np.ndarray:
        out = np.array([float(getattr(m, name)) for m in items])
        out.setflags(write=False)
        return out

    return MemberTable(
        L=col("L"),
        EI=col("EI"),
        ES=col("ES"),
        kGS=col("kGS"),
        rhoS=col("rhoS"),
        rhoI=col("rhoI"),
        theory=items[0].theory,
    )


def _wavenumbers(w2, EI, rhoS, rhoI, kGS, timoshenko: bool):
    """mu_+, mu_-, g_+, g_- (see :class:`Wavenumbers`) for broadcastable arrays."""
    if not timoshenko:
        a2 = np.sqrt(w2 * rhoS / EI)
        return a2, -a2, a2, -a2
    a = EI * rhoS / (kGS * rhoI)  # E / (k G)
    b = w2 * rhoI * (1.0 + a)
    disc = np.sqrt((w2 * rhoI * (1.0 - a)) ** 2 + 4.0 * w2 * rhoS * EI)
    bd = b + disc
    mu_minus = -bd / (2.0 * EI)
    # c / EI with c = omega^2 rho S (omega^2 / omega_c^2 - 1), factored to keep its sign exact
    w_over = np.sqrt(w2 * rhoI / kGS)
    c = w2 * rhoS * (w_over - 1.0) * (w_over + 1.0)
    pos = np.real(bd) > 0  # real part: complex moduli (a loss factor) pass through
    mu_plus = np.where(pos, -2.0 * c / np.where(pos, bd, 1.0), 0.0)
    q = w2 * rhoS / kGS
    g_plus = mu_plus + q
    g_minus = mu_minus + q
    prod = -w2 * rhoS / EI
    # recompute the factor that suffered more cancellation from the exact product
    tiny = np.finfo(float).tiny
    canc_plus = (np.abs(mu_plus) + q) / np.maximum(np.abs(g_plus), tiny)
    canc_minus = (np.abs(mu_minus) + q) / np.maximum(np.abs(g_minus), tiny)
    use_minus = (canc_plus > canc_minus) & (g_minus != 0)
    use_plus = (canc_plus <= canc_minus) & (g_plus != 0)
    g_plus2 = np.where(use_minus, prod / np.where(use_minus, g_minus, 1.0), g_plus)
    g_minus2 = np.where(use_plus, prod / np.where(use_plus, g_plus, 1.0), g_minus)
    return mu_plus, mu_minus, g_plus2, g_minus2


def _regime_of(mu_plus, mu_minus, length) -> np.ndarray:
    z1 = np.sqrt(np.abs(mu_plus)) * length
    z2 = np.sqrt(np.abs(mu_minus)) * length
    return np.where(z1 > TAU, 2, np.where(z2 > Z2_HYBRID, 1, 0))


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
    (never used there)."""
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
    cos and sin are (1, C) and (0, S)."""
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
        mu_p, mu_m, g_p, g_m = _wavenumbers(
            w2m, table.EI, table.rhoS, table.rhoI, table.kGS, table.timoshenko
        )
        mu_p, mu_m = np.broadcast_to(mu_p, (m, n)), np.broadcast_to(mu_m, (m, n))
        g_p, g_m = np.broadcast_to(g_p, (m, n)), np.broadcast_to(g_m, (m, n))
        which = _regime_of(mu_p, mu_m, table.L)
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
        mu_p, mu_m, g_p, g_m = _wavenumbers(
            w2m, table.EI, table.rhoS, table.rhoI, table.kGS, table.timoshenko
        )
        mu_p, mu_m = np.broadcast_to(mu_p, (m, n)), np.broadcast_to(mu_m, (m, n))
        g_p, g_m = np.broadcast_to(g_p, (m, n)), np.broadcast_to(g_m, (m, n))
        which = _regime_of(mu_p, mu_m, table.L) if basis is None else basis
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
    return basis_states(table, _checked_omega(omega), basis=basis).states


def _checked_omega(omega) -> np.ndarray:
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if omega.ndim != 1 or np.any(omega < 0) or not np.all(np.isfinite(omega)):
        raise ValueError(f"omega must be finite circular frequencies >= 0 (rad/s); got {omega!r}")
    return omega


def regime(mem: Member, omega: np.ndarray) -> np.ndarray:
    """Which bending basis is used at each frequency, shape (m,) of int.

    0: balanced matrix exponential (low frequency: both growth and oscillation small);
    1: hybrid, entire rotation-normalised pair for mu_+ with the trigonometric pair for mu_-
    (near the Timoshenko cut-off, where mu_+ passes through 0 but mu_- is large);
    2: closed forms with end-decaying exponentials (z1 = sqrt(|mu_+|) L > TAU).
    """
    wn = wavenumbers(mem, np.asarray(omega, dtype=float))
    return _regime_of(wn.mu_plus, wn.mu_minus, mem.L)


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


_GL_T, _GL_W = np.polynomial.legendre.leggauss(16)


def gauss_rule(mem: Member, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre points (m) and weights on [0, L] that integrate products of the
    fields of ``mem`` at ``omega`` to machine precision: 16 points on every segment of at most
    half a wavelength of the fastest field (a degree-31 rule on half a period).

    Returns
    -------
    x, w : ndarray, shape (p,)
    """
    wn = wavenumbers(mem, np.array([float(omega)]))
    k_max = max(
        math.sqrt(abs(float(wn.mu_minus[0]))),
        0.0 if mem.axially_rigid else float(omega) / mem.wave_speed,
    )
    segments = max(1, math.ceil(k_max * mem.L / math.pi))
    h = mem.L / segments
    left = h * np.arange(segments)
    x = (left[:, None] + 0.5 * h * (_GL_T[None, :] + 1.0)).ravel()
    w = np.tile(0.5 * h * _GL_W, segments)
    return x, w


def strain_energies(mem: Member, omega: float, coefficients: np.ndarray) -> tuple[float, float]:
    """Axial and flexural (bending + shear) strain energy of one member's field.

    Parameters
    ----------
    mem : Member
    omega : float
        Circular frequency, rad/s.
    coefficients : ndarray, shape (6,)
        Coefficients of the basis of :func:`member_states` at ``omega``.

    Returns
    -------
    axial, flexural : float
        Strain energies, J (per unit amplitude of the coefficients). The axial energy of an
        inextensible member is 0.
    """
    x, w = gauss_rule(mem, omega)
    states = member_states(mem, None, np.array([omega]), x)[0] @ coefficients
    if mem.axially_rigid:
        axial = 0.0
    else:
        axial = 0.5 * float(np.sum(w * states[:, N] ** 2) / mem.ES)
    flex = 0.5 * float(np.sum(w * states[:, M] ** 2) / mem.EI)
    if mem.timoshenko:
        flex += 0.5 * float(np.sum(w * states[:, T] ** 2) / mem.kGS)
    return axial, flex
