"""Upper bounds on the lowest natural frequencies: a Rayleigh-Ritz model of exact static shapes.

Each link is cut into s_i equal pieces; on every piece the trial functions are the exact
static solutions of its field equations (cubic V, quadratic Psi with the constant shear strain
of the Timoshenko theory, linear U; U constant for an inextensible link), which are
conforming, so the eigenvalues of the pencil (K(0), -dK/d(omega^2)(0)) of the pieces
(:func:`analytic.dynamic_stiffness.structure.member_pencil`), assembled with the joint springs and
bodies on the deformation coordinates of the cut chain, are Rayleigh-Ritz values: by the min-max
principle the k-th of them is an upper bound on the k-th natural frequency of the
manipulator, and they converge to it as the pieces shrink (the static shapes of the pieces are
exact at omega = 0; errors fall like h^2 for the axial and h^4 for the bending motion).

Two cuttings, s and a finer s', give two upper bounds; their difference is a conservative
size of the finer one's error (at least three times that error when the error falls at least
like h^2 and s' >= 2 s). The solver puts its first Wittrick-Williams counts just below the
finer bound (:mod:`analytic.dynamic_stiffness.roots`), where they bracket the roots in one batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analytic.dynamic_stiffness.structure import Layout, assemble, geometry, layout, member_pencil
from analytic.member.constants import MemberTable
from flexmodes.formulas import bending_wavenumbers

#: Sub-pieces per half wavelength of the fastest wave of a link at the top wanted frequency
#: in the finer model: 3 pieces of Hermite-cubic-like shapes put the bending frequency error
#: near 1e-3 (about (k h)^4 / 1440 with k h = pi / 3) and the axial one near 1e-2.
PIECES_PER_HALF_WAVE = 3.0

#: The coarser model has at least this many DOFs per wanted frequency (so that the finer one,
#: at least twice as fine, resolves them).
DOFS_PER_MODE = 2.0


@dataclass(frozen=True)
class ChainSpec:
    """The posture-independent constants of a chain under one theory.

    Attributes
    ----------
    table : MemberTable
        The links' section constants and theory.
    tip_mass, tip_inertia : ndarray, shape (n,)
        kg, kg m^2.
    joint_k : tuple of (float or None), length n
        k_T of joint i + 1 (index 0 the shoulder), None for rigid.
    """

    table: MemberTable
    tip_mass: np.ndarray
    tip_inertia: np.ndarray
    joint_k: tuple

    @property
    def n(self) -> int:
        """Number of links."""
        return self.table.n

    @property
    def dofs_per_piece(self) -> int:
        """Deformation coordinates of one piece (e, b, r, or b, r inextensible)."""
        return 2 if self.table.axially_rigid else 3

    def wavenumber(self, omega: float) -> np.ndarray:
        """The largest wavenumber of each link at omega (bending sqrt(-mu_-) and, unless
        inextensible, axial omega / c), 1/m, shape (n,)."""
        t = self.table
        _, mu_minus, _, _ = bending_wavenumbers(
            omega * omega, t.EI, t.rhoS, t.rhoI, t.kGS, timoshenko=t.timoshenko
        )
        k = np.sqrt(-mu_minus)
        if not t.axially_rigid:
            k = np.maximum(k, omega / t.wave_speed)
        return k


@dataclass(frozen=True)
class RitzModel:
    """A cut chain: s_i pieces on link i, posture independent.

    Attributes
    ----------
    pieces : ndarray of int, shape (n,)
    lay : Layout
        The DOFs of the cut chain (its inner cuts are rigid, straight joints).
    k0, m1 : ndarray, shape (n_pieces, 6, 6)
        Static stiffness and mass of every piece on its deformation coordinates.
    lengths, tip_mass, tip_inertia : ndarray, shape (n_pieces,)
        The bodies on the last piece of each link.
    joints : ndarray of int, shape (n - 1,)
        Where the manipulator's joints 2..n sit among the n_pieces - 1 cuts.
    """

    pieces: np.ndarray
    lay: Layout
    k0: np.ndarray
    m1: np.ndarray
    lengths: np.ndarray
    tip_mass: np.ndarray
    tip_inertia: np.ndarray
    joints: np.ndarray

    @property
    def n_dofs(self) -> int:
        """DOFs of the cut chain."""
        return self.lay.n_dofs


def ritz_model(spec: ChainSpec, pieces: np.ndarray) -> RitzModel:
    """The :class:`RitzModel` of ``spec`` with ``pieces[i]`` pieces on link i."""
    pieces = np.asarray(pieces, dtype=int)
    owner = np.repeat(np.arange(spec.n), pieces)
    last = np.cumsum(pieces) - 1
    first = last - pieces + 1
    t = spec.table
    lengths = t.L[owner] / pieces[owner]
    tip_mass = np.zeros(owner.size)
    tip_inertia = np.zeros(owner.size)
    tip_mass[last] = spec.tip_mass
    tip_inertia[last] = spec.tip_inertia
    joint_k = [None] * owner.size
    for i in range(spec.n):
        joint_k[first[i]] = spec.joint_k[i]
    k0, m1 = member_pencil(
        lengths,
        t.EI[owner],
        t.ES[owner],
        t.kGS[owner],
        t.rhoS[owner],
        t.rhoI[owner],
        t.axially_rigid,
    )
    return RitzModel(
        pieces=pieces,
        lay=layout(owner.size, t.axially_rigid, tuple(joint_k)),
        k0=k0,
        m1=m1,
        lengths=lengths,
        tip_mass=tip_mass,
        tip_inertia=tip_inertia,
        joints=first[1:] - 1,
    )


def pencil(model: RitzModel, angles_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The assembled stiffness and mass of the cut chain in P postures, (P, N, N) each.

    Parameters
    ----------
    angles_deg : ndarray, shape (P, n - 1)
        theta_2 ... theta_n of each posture, degrees.
    """
    angles = np.asarray(angles_deg, dtype=float)
    p = angles.shape[0]
    cuts = np.zeros((p, model.lengths.size - 1))
    cuts[:, model.joints] = angles
    geo = geometry(model.lay, model.lengths, model.tip_mass, model.tip_inertia, cuts)
    k = assemble(model.k0[None], geo.relative, springs=np.diag(model.lay.springs))
    m = assemble(model.m1[None], geo.relative, springs=geo.bodies)
    return k, m


def ritz_frequencies(
    model: RitzModel, angles_deg: np.ndarray, shift: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh-Ritz circular frequencies of the cut chain in P postures.

    Formulation: docs/FORMULATION.md (R.3).

    The pencil is solved inverted and shifted, M x = mu (K + shift M) x, mu = 1 / (lambda +
    shift): the wanted lowest lambda are then the largest mu, each accurate to about eps
    relative to the largest mu (1 / shift at most), so that the huge axial and spring
    stiffnesses of the cut chain cost the low frequencies no precision (solved the usual way
    round they would be accurate only to eps times the largest lambda, 1e-5 relative and
    worse on slender links), and the shift keeps K + shift M positive definite with pins.

    Parameters
    ----------
    model : RitzModel
    angles_deg : ndarray, shape (P, n - 1)
    shift : float
        > 0, rad^2/s^2; best of the order of the lowest wanted omega^2 (any value within a
        few decades of the spectrum serves).

    Returns
    -------
    omega : ndarray, shape (P, N)
        Ascending, rad/s (the rigid-body modes of pinned joints near 0).
    rounding : ndarray, shape (P, N)
        A bound on the absolute rounding error of each omega^2 (8 eps N (lambda + shift)^2 /
        shift).
    """
    k, m = pencil(model, angles_deg)
    a = k + shift * m
    # Jacobi scaling, then the Cholesky reduction to a standard symmetric problem
    d = 1.0 / np.sqrt(np.einsum("pii->pi", a))
    a = a * d[:, :, None] * d[:, None, :]
    m = m * d[:, :, None] * d[:, None, :]
    inv = np.linalg.inv(np.linalg.cholesky(a))
    c = inv @ m @ np.swapaxes(inv, -1, -2)
    mu = np.linalg.eigvalsh(0.5 * (c + np.swapaxes(c, -1, -2)))[:, ::-1]
    top = mu[:, :1]
    with np.errstate(divide="ignore"):
        lam = np.where(mu > 0, 1.0 / mu - shift, np.inf)
    eps = np.finfo(float).eps
    rounding = 8.0 * eps * model.n_dofs * top * (lam + shift) ** 2
    return np.sqrt(np.maximum(lam, 0.0)), rounding


def coarse_pieces(spec: ChainSpec, wanted: int) -> np.ndarray:
    """Pieces per link of the coarser model: at least DOFS_PER_MODE DOFs per wanted mode."""
    total = DOFS_PER_MODE * (wanted + 2) / (spec.n * spec.dofs_per_piece)
    return np.full(spec.n, max(1, math.ceil(total)))


def fine_pieces(spec: ChainSpec, coarse: np.ndarray, omega_top: float) -> np.ndarray:
    """Pieces per link of the finer model: twice the coarser, and at least
    PIECES_PER_HALF_WAVE a half wavelength of each link's fastest wave at ``omega_top``."""
    half_waves = spec.wavenumber(float(omega_top)) * spec.table.L / math.pi
    need = np.ceil(PIECES_PER_HALF_WAVE * half_waves).astype(int)
    return np.maximum(2 * coarse, need)


__all__ = [
    "ChainSpec",
    "RitzModel",
    "coarse_pieces",
    "fine_pieces",
    "pencil",
    "ritz_frequencies",
    "ritz_model",
]


@dataclass(frozen=True)
class Estimates:
    """Upper bounds on the lowest natural frequencies of P postures (:func:`estimates`).

    Attributes
    ----------
    upper : ndarray, shape (P, K)
        The finer model's Rayleigh-Ritz frequencies, rad/s, ascending (pins' zeros first).
    spread : ndarray, shape (P, K)
        The coarser model's frequencies less the finer one's (>= 0 but for rounding), rad/s:
        a conservative size of the finer model's error.
    rounding : ndarray, shape (P, K)
        A bound on the rounding error of ``upper``, rad/s.
    dofs : tuple of int
        DOFs of the coarser and the finer model.
    """

    upper: np.ndarray
    spread: np.ndarray
    rounding: np.ndarray
    dofs: tuple[int, int]


def estimates(
    spec: ChainSpec,
    angles_deg: np.ndarray,
    count: int,
    shift: float,
    *,
    max_dofs: int | None = None,
) -> Estimates | None:
    """Two Rayleigh-Ritz models of the chain in P postures and the ``count`` lowest values.

    Formulation: docs/FORMULATION.md (R.3, R.4).

    The coarser model has :func:`coarse_pieces`; the finer one :func:`fine_pieces` at the
    coarser model's bound on frequency ``count`` (the largest over the postures), so that it
    resolves every wanted mode. ``count`` counts the pins' zero modes too. None when either
    model would have more than ``max_dofs`` DOFs: their dense eigenproblems cost O(N^3), and
    a model that large (a thick link whose many wanted modes span short waves) costs more
    than the counts it would save.
    """
    coarse = coarse_pieces(spec, count)
    m_a = ritz_model(spec, coarse)
    if max_dofs is not None and m_a.n_dofs > max_dofs:
        return None
    w_a, _ = ritz_frequencies(m_a, angles_deg, shift)
    top = float(np.max(w_a[:, min(count, w_a.shape[1] - 1)]))
    m_b = ritz_model(spec, fine_pieces(spec, coarse, top))
    if max_dofs is not None and m_b.n_dofs > max_dofs:
        return None
    w_b, r_b = ritz_frequencies(m_b, angles_deg, shift)
    k = min(count, w_a.shape[1])
    upper = w_b[:, :k]
    # the rounding of omega^2 (absolute) as a bound on that of omega
    with np.errstate(divide="ignore", invalid="ignore"):
        rounding = np.where(upper > 0, r_b[:, :k] / (2.0 * upper), np.sqrt(r_b[:, :k]))
    return Estimates(
        upper=upper,
        spread=w_a[:, :k] - upper,
        rounding=rounding,
        dofs=(m_a.n_dofs, m_b.n_dofs),
    )
