"""The constants of one link (:class:`Member`) or of several (:class:`MemberTable`) under
one theory, the state indices U, V, PSI, N, T, M, and the checks and helpers that need
nothing else: the shear parameter and its limit, and cos/sin of joint angles exact at
multiples of 90 degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flexmodes.model import Link, check_theory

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
        """Reference force F = E I / L^2, N (moments are scaled by F L).

        Formulation: docs/FORMULATION.md (B.2).
        """
        return self.EI / self.L**2

    @property
    def state_scales(self) -> np.ndarray:
        """Reference sizes of (U, V, Psi, N, T, M): (L, L, 1, F, F, F L), shape (6,).

        Formulation: docs/FORMULATION.md (B.2).
        """
        f = self.force_scale
        return np.array([self.L, self.L, 1.0, f, f, f * self.L])

    @property
    def wave_speed(self) -> float:
        """Bar wave speed sqrt(E S / (rho S)), m/s.

        Formulation: docs/FORMULATION.md (F.9).
        """
        return math.sqrt(self.ES / self.rhoS)

    @property
    def cutoff_omega(self) -> float:
        """Timoshenko cut-off sqrt(k G S / (rho I)), rad/s (``inf`` for Euler-Bernoulli).

        Formulation: docs/FORMULATION.md (F.7).
        """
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
