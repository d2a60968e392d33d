"""One link as an exact member: its constants (:mod:`~analytic.member.constants`), its
bending wavenumbers and basis regimes (:mod:`~analytic.member.wavenumbers`), the numerically
bounded basis of its fields (:mod:`~analytic.member.basis`) and its strain energies
(:mod:`~analytic.member.energies`). Both exact methods and the mode shapes are built on it.

State ordering everywhere: index 0..5 = U, V, Psi, N, T, M (SI: m, m, rad, N, N, N m); basis
ordering: 0, 1 axial; 2..5 bending.
"""

from __future__ import annotations

from analytic.member.basis import BasisStates, basis_states, end_states, member_states
from analytic.member.constants import (
    PSI,
    M,
    Member,
    MemberTable,
    N,
    T,
    U,
    V,
    member,
    member_table,
)
from analytic.member.energies import gauss_rule, strain_energies
from analytic.member.wavenumbers import Wavenumbers, regime, regime_breakpoints, wavenumbers

__all__ = [
    "PSI",
    "BasisStates",
    "M",
    "Member",
    "MemberTable",
    "N",
    "T",
    "U",
    "V",
    "Wavenumbers",
    "basis_states",
    "end_states",
    "gauss_rule",
    "member",
    "member_states",
    "member_table",
    "regime",
    "regime_breakpoints",
    "strain_energies",
    "wavenumbers",
]
