"""The degrees of freedom of a chain and the frequency-independent assembly operators.

The DOFs are *deformation coordinates*, link by link:

- psi1(0): the rotation of the shoulder, if it is elastic (its spring k_1 acts on it alone;
  k_1 = 0 is a pin); none if it is clamped;
- e_i: the extension U_i(L) - U_i(0) of link i (none for an inextensible link: U_i(0) =
  U_i(L) is then an exact constraint, eliminated, never a penalty);
- b_i: the deflection V_i(L) - V_i(0) - L_i Psi_i(0) of the end of link i from the tangent
  at its start, and r_i: its bending rotation Psi_i(L) - Psi_i(0);
- dpsi_{i+1}: the rotation Psi_{i+1}(0) - Psi_i(L) of joint i+1 if it is elastic (its spring
  acts on it alone); none if it is rigid.

Everything else follows linearly: Psi_i(0) = psi1(0) + sum_{k<i} (r_k + dpsi_{k+1}) and
u(O_{i+1}) = u(O_i) + e_i e_i + (b_i + L_i Psi_i(0)) n_i, with e_i, n_i the axis and normal of
link i (angles relative to link 1: theta_1 never enters).

Why: the stiffnesses of a chain span many orders of magnitude (a slender link's axial E S / L
is 12 (L / h)^2 times its bending 12 E I / L^3, 1e7 for the paper's arm; a stiff joint spring
can be 1e11 times its links' 4 E I / L; a stout link 1e6 times a slender neighbour). On nodal
displacements each stiffness reaches the soft modes only through the cancellation of its
large entries (a rigid-body motion of a stiff member must cost nothing), which keeps eps times
the stiffness ratio of precision: 1e-10 and worse was measured. On deformation coordinates
each stiffness acts on its own coordinates, and a member's rigid-body motions enter through
its matrix on (U0, V0, Psi0), which is purely inertial and computed as such, without
cancellation (:mod:`analytic.dynamic_stiffness.stiffness`, ``local_rel``).

Every quantity is carried in scaled DOFs q_hat = q / scale, a frequency-independent
congruence that keeps the assembled matrix O(1) without changing its inertia.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from analytic.dynamic_stiffness.chain import Chain, chain
from analytic.dynamic_stiffness.roots import ChainPlan, Postures, make_chain_plan, make_postures
from analytic.dynamic_stiffness.stiffness import evaluate_members
from analytic.dynamic_stiffness.structure import assemble
from analytic.member.constants import MemberTable, member_table
from flexmodes.model import Manipulator


@dataclass(frozen=True)
class DofMap:
    """Degrees of freedom of one manipulator under one theory, and its assembly operators.

    Attributes
    ----------
    table : MemberTable
    labels : tuple of str
        Name of each DOF: ``"psi1(0)"``, ``"e1"``, ``"b1"``, ``"r1"``, ``"dpsi2"``, ...
    gather : ndarray, shape (n, 6, N)
        End displacements of link i in its frame, (U0, V0, Psi0, UL, VL, PsiL) =
        gather[i] @ q, q in physical (unscaled) DOFs.
    relative : ndarray, shape (n, 6, N)
        The same on the member's own deformation coordinates (U0, V0, Psi0, e, b, r), each
        of the last three a single unit entry (e zero for an inextensible link).
    translations : ndarray, shape (n + 1, 2, N)
        Translation of node O_j, in the frame of link 1, = translations[j - 1] @ q.
    springs : ndarray, shape (N, N)
        Joint springs (diagonal: each acts on its joint's own rotation).
    bodies : ndarray, shape (N, N)
        Mass matrix of the lumped bodies: M_i on both translations of O_{i+1}, J_i on
        Psi_i(L).
    scale : ndarray, shape (N,)
        q = scale * q_hat.
    chain : Chain
        The data of the link-by-link factorisation (:mod:`analytic.dynamic_stiffness.chain`).
    """

    table: MemberTable
    labels: tuple[str, ...]
    gather: np.ndarray
    relative: np.ndarray
    translations: np.ndarray
    springs: np.ndarray
    bodies: np.ndarray
    scale: np.ndarray
    chain: Chain

    @property
    def n_dofs(self) -> int:
        """Number of DOFs N."""
        return len(self.labels)

    @cached_property
    def gather_hat(self) -> np.ndarray:
        """End displacements from scaled DOFs, shape (n, 6, N)."""
        out = self.gather * self.scale[None, None, :]
        out.setflags(write=False)
        return out

    @cached_property
    def gather_rel(self) -> np.ndarray:
        """Deformation coordinates of each member from scaled DOFs, shape (n, 6, N): the
        coordinates of ``local_rel`` (:class:`analytic.dynamic_stiffness.stiffness.MemberEval`)."""
        out = self.relative * self.scale[None, None, :]
        out.setflags(write=False)
        return out

    @cached_property
    def scaled_hat(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joint springs and lumped bodies on the scaled DOFs, S K_springs S and
        S M_bodies S, shape (N, N) each, and the stacked G^T of ``gather_rel`` (N, 6 n),
        contiguous, for :func:`assemble_hat`."""
        s = self.scale
        springs = self.springs * s[:, None] * s[None, :]
        bodies = self.bodies * s[:, None] * s[None, :]
        n, _, ndof = self.gather_rel.shape
        gather_t = np.ascontiguousarray(self.gather_rel.reshape(6 * n, ndof).T)
        return springs, bodies, gather_t


def dof_map(manipulator: Manipulator, theory: str) -> DofMap:
    """The :class:`DofMap` of ``manipulator`` under ``theory``.

    Formulation: docs/FORMULATION.md (D.4).
    """
    plan = make_chain_plan(manipulator, theory)
    angles = np.array([[j.angle_deg for j in manipulator.joints[1:]]])
    return dof_map_of(plan, make_postures(plan, angles), 0)


def dof_map_of(plan: ChainPlan, ps: Postures, p: int) -> DofMap:
    """The :class:`DofMap` of posture ``p`` of ``ps`` (the same DOFs, operators and scaling
    as the posture-batched solver's, :mod:`analytic.dynamic_stiffness.roots`)."""
    geo = ps.geo
    arrays = {
        "gather": geo.gather[p].copy(),
        "relative": geo.relative[p].copy(),
        "translations": geo.translations[p].copy(),
        "springs": np.diag(plan.lay.springs),
        "bodies": geo.bodies[p].copy(),
        "scale": ps.scale[p].copy(),
    }
    for arr in arrays.values():
        arr.setflags(write=False)
    manip = plan.manipulator
    if manip.n_links > 1:
        manip = manip.with_angles(ps.angles[p].tolist())
    return DofMap(
        table=plan.table, labels=plan.lay.labels, chain=chain(manip, plan.theory), **arrays
    )


def apply_hat(dofs: DofMap, local: np.ndarray, omega: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """K_hat(omega) q_hat without assembling K_hat (O(n N) a vector).

    Formulation: docs/FORMULATION.md (D.7).

    Parameters
    ----------
    dofs : DofMap
    local : ndarray, shape (m, n, 6, 6)
        The members' ``local_rel`` at omega.
    omega : ndarray, shape (m,)
    q_hat : ndarray, shape (m, N)
    """
    g = dofs.gather_rel
    s = dofs.scale
    u = np.einsum("iaj,mj->mia", g, q_hat)
    f = np.einsum("miab,mib->mia", local, u)
    out = np.einsum("iaj,mia->mj", g, f)
    q = q_hat * s[None, :]
    out += (q @ dofs.springs.T - (omega**2)[:, None] * (q @ dofs.bodies.T)) * s[None, :]
    return out


def assemble_hat(dofs: DofMap, omega: np.ndarray, *, local: np.ndarray | None = None) -> np.ndarray:
    """Assembled dynamic stiffness in scaled DOFs, shape (m, N, N).

    Formulation: docs/FORMULATION.md (D.7).

    K_hat(omega) = sum_i G_i^T K_i(omega) G_i + S (K_springs - omega^2 M_bodies) S with
    G_i = gather_rel[i] and K_i the member stiffness on its deformation coordinates
    (U0, V0, Psi0, e, b, r) (``local_rel`` of
    :func:`analytic.dynamic_stiffness.stiffness.evaluate_members`, which may be passed as ``local``
    to avoid recomputing it).
    """
    omega = np.asarray(omega, dtype=float)
    if local is None:
        local = evaluate_members(dofs.table, omega).local_rel
    springs, bodies, gather_t = dofs.scaled_hat
    return assemble(
        local, dofs.gather_rel, springs=springs, bodies=bodies, omega=omega, gather_t=gather_t
    )


__all__ = ["DofMap", "apply_hat", "assemble_hat", "dof_map", "member_table"]
