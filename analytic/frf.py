"""Exact frequency responses from the dynamic stiffness matrix itself (no modal truncation).

At each frequency the assembled dynamic stiffness K(omega) of :mod:`analytic.dynamic_stiffness`
is solved for the generalised forces of unit inputs, K q = f, and the outputs are read from q
and from the link fields that q implies (member coefficients c = D^{-1} d of the basis of
:mod:`analytic.member.basis`, whose states give N and M anywhere on a link). Every mode, however
high, is in it.

Damping: a structural loss factor eta_i per link, as the complex moduli E (1 + i eta_i) and
G (1 + i eta_i) (hysteretic damping; the bodies and joint springs stay undamped). Undamped,
the solver's own assembly on deformation coordinates is used, free of the cancellation of
stiff members' rigid motions (:mod:`analytic.dynamic_stiffness.dofs`); damped, the complex member
matrices are assembled on the nodal end displacements (:attr:`DofMap.gather`), which costs
about eps times the ratio of the stiffest member stiffness to the dynamic stiffness of the
response in relative precision (1e-9 on the bundled arms at a tenth of their first frequency).

Inputs and outputs are those of :mod:`flexmodes.channels`: a torque across an elastic joint
does work on the joint's own DOF (its relative rotation), a force on a joint point on that
point's translation; a base rotation (angular acceleration alpha of the ground) loads the arm
with the inertia of its rigid rotation, f = K_free(omega) r alpha / omega^2, K_free the
dynamic stiffness of the arm on a free shoulder and r its rigid rotation about O_1 (the
shoulder's rotation DOF), and outputs are relative to the turning ground.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from analytic.dynamic_stiffness.dofs import DofMap, assemble_hat, dof_map
from analytic.dynamic_stiffness.stiffness import (
    AXIAL,
    BENDING,
    end_matrices,
    evaluate_members,
    local_stiffness,
)
from analytic.dynamic_stiffness.structure import assemble
from analytic.member.basis import basis_states
from analytic.member.constants import M, MemberTable, N, member_table
from flexmodes.blas import one_blas_thread
from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
    check_channels,
)
from flexmodes.modal import FrequencyResponse, check_grid
from flexmodes.model import Manipulator, check_theory


def loss_factors(manipulator: Manipulator, loss_factor) -> np.ndarray:
    """One loss factor per link, shape (n,), from a number or a sequence; ValueError else."""
    eta = np.asarray(loss_factor, dtype=float)
    if eta.ndim == 0:
        eta = np.full(manipulator.n_links, float(eta))
    if eta.shape != (manipulator.n_links,) or not np.all(np.isfinite(eta)) or np.any(eta < 0):
        raise ValueError(
            f"loss_factor must be a number >= 0 or one per link ({manipulator.n_links}); got "
            f"{np.asarray(loss_factor)!r}"
        )
    return eta


def complex_table(table: MemberTable, eta: np.ndarray) -> MemberTable:
    """The members with complex moduli E (1 + i eta), G (1 + i eta).

    Formulation: docs/FORMULATION.md (Q.6).
    """
    f = 1.0 + 1j * eta
    # an Euler-Bernoulli member's infinite shear stiffness stays real (inf * i is NaN)
    kgs = table.kGS * f if table.timoshenko else table.kGS
    return replace(table, EI=table.EI * f, ES=table.ES * f, kGS=kgs)


def _label_index(dm: DofMap, joint: int) -> int:
    return dm.labels.index("psi1(0)" if joint == 1 else f"dpsi{joint}")


def _global_rows(manipulator: Manipulator, dm: DofMap, point: int, direction: str) -> np.ndarray:
    """The row r with r . q = the global x or y translation of O_point, shape (N,)."""
    # translations are in the frame of link 1; the global frame is turned by theta_1
    c, s = np.cos(manipulator.joints[0].angle), np.sin(manipulator.joints[0].angle)
    t = dm.translations[point - 1]
    return c * t[0] - s * t[1] if direction == "x" else s * t[0] + c * t[1]


def _assembled(dm: DofMap, table: MemberTable, omega: np.ndarray, damped: bool):
    """K_hat (f, N, N) on scaled DOFs; per-member pieces for the fields."""
    if not damped:
        members = evaluate_members(table, omega)
        return assemble_hat(dm, omega, local=members.local_rel), members, None
    states = basis_states(table, omega).states
    k_loc = local_stiffness(table, omega, states=states)
    springs, bodies, _ = dm.scaled_hat
    k = assemble(k_loc, dm.gather_hat, springs=springs, bodies=bodies, omega=omega)
    return k, None, states


def _coefficients(dm, table, omega, q, members, states) -> np.ndarray:
    """Basis coefficients of every member for DOF vectors q (f, N, k) (physical), (f, n, 6, k)."""
    f_count, n = omega.size, table.n
    k = q.shape[-1]
    coef = np.zeros((f_count, n, 6, k), dtype=q.dtype)
    if members is not None:
        d = np.einsum("iaj,fjk->fiak", dm.relative, q)  # (U0, V0, Psi0, e, b, r)
        coef[:, :, 2:6] = np.linalg.solve(members.d_bending_rel, d[:, :, BENDING])
        if not table.axially_rigid:
            dax = members.axial_rel_all()[0]
            coef[:, :, 0:2] = np.linalg.solve(dax, d[:, :, AXIAL])
        return coef
    d = np.einsum("iaj,fjk->fiak", dm.gather, q)  # (U0, V0, Psi0, UL, VL, PsiL)
    dmat, _ = end_matrices(states)
    coef[:, :, 2:6] = np.linalg.solve(dmat[:, :, BENDING][..., 2:6], d[:, :, BENDING])
    if not table.axially_rigid:
        coef[:, :, 0:2] = np.linalg.solve(dmat[:, :, AXIAL][..., 0:2], d[:, :, AXIAL])
    return coef


def frequency_response(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    inputs: tuple,
    outputs: tuple,
    omega,
    loss_factor=0.0,
) -> FrequencyResponse:
    """Exact receptances of ``outputs`` to ``inputs`` on a frequency grid.

    Formulation: docs/FORMULATION.md (Q.6, D.7).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    inputs, outputs : tuple of channels (:mod:`flexmodes.channels`)
    omega : array_like, shape (f,)
        Circular frequencies, rad/s, >= 0 (> 0 with a base input). At a natural frequency
        of the undamped arm the response is infinite (and so returned).
    loss_factor : float or sequence of float
        Structural loss factor eta of every link or of each link, >= 0.

    Returns
    -------
    FrequencyResponse
        ``solver="analytic"``, ``method="dynamic stiffness"``; H of shape (f, n_out, n_in).
    """
    check_theory(theory)
    inputs, outputs = tuple(inputs), tuple(outputs)
    check_channels(manipulator, inputs, outputs)
    w = check_grid(omega)
    base = any(isinstance(i, BaseRotation) for i in inputs)
    if base and np.any(w == 0):
        raise ValueError("a base input (an angular acceleration) needs omega > 0")
    eta = loss_factors(manipulator, loss_factor)
    damped = bool(np.any(eta > 0))
    with one_blas_thread(), np.errstate(divide="ignore", invalid="ignore"):
        h = _response(manipulator, theory, inputs, outputs, w, eta, damped)
    return FrequencyResponse(
        omega=w,
        H=h,
        inputs=inputs,
        outputs=outputs,
        solver="analytic",
        method="dynamic stiffness",
        details={"theory": theory, "loss_factor": eta.tolist()},
    )


def _response(manipulator, theory, inputs, outputs, w, eta, damped) -> np.ndarray:
    dm = dof_map(manipulator, theory)
    table = member_table(manipulator.links, theory)
    if damped:
        table = complex_table(table, eta)
    k_hat, members, states = _assembled(dm, table, w, damped)
    ndof = dm.n_dofs
    forces = np.zeros((w.size, ndof, len(inputs)), dtype=k_hat.dtype)
    for col, inp in enumerate(inputs):
        if isinstance(inp, JointTorque):
            forces[:, _label_index(dm, inp.joint), col] = 1.0
        elif isinstance(inp, PointForce):
            forces[:, :, col] = _global_rows(manipulator, dm, inp.point, inp.direction)
        else:
            forces[:, :, col] = _base_force(manipulator, theory, dm, table, w, damped)
    s = dm.scale
    q_hat = np.linalg.solve(k_hat, forces * s[None, :, None])
    q = q_hat * s[None, :, None]
    out = np.zeros((w.size, len(outputs), len(inputs)), dtype=complex)
    coef = None
    if any(isinstance(o, Strain) for o in outputs):
        # the fields of the absolute motion are the members' homogeneous solutions (a base
        # input's relative motion carries the rigid rotation's distributed inertia)
        free, q_abs = _absolute(manipulator, theory, dm, q, inputs, w)
        coef = _coefficients(free, table, w, q_abs, members, states)
    for row, o in enumerate(outputs):
        if isinstance(o, JointAngle):
            out[:, row] = q[:, _label_index(dm, o.joint)]
        elif isinstance(o, PointMotion):
            r = _global_rows(manipulator, dm, o.point, o.direction)
            val = np.einsum("j,fjk->fk", r, q)
            out[:, row] = val if o.kind == "displacement" else -(w**2)[:, None] * val
        elif isinstance(o, Strain):
            i = o.link - 1
            x = np.zeros((table.n, 1))
            x[i, 0] = o.x
            st = basis_states(table, w, x).states[:, i, 0]  # (f, 6, 6)
            fields = np.einsum("fsb,fbk->fsk", st, coef[:, i])
            axial = 0.0 if table.axially_rigid else fields[:, N] / table.ES[i]
            out[:, row] = axial - o.fibre_of(manipulator) * fields[:, M] / table.EI[i]
    return out


def _absolute(manipulator, theory, dm, q, inputs, w):
    """The DOF map and DOF vectors (f, N', k) of the absolute motion: the ground turned by
    theta_b = -alpha / omega^2 for a base input (a unit angular acceleration alpha), not at
    all for the others."""
    base = np.array([isinstance(i, BaseRotation) for i in inputs])
    if not base.any():
        return dm, q
    theta = np.where(base[None, :], -1.0 / (w**2)[:, None], 0.0)  # (f, k)
    if manipulator.joints[0].is_rigid:
        free = dof_map(manipulator.with_joint_stiffness(1, 0.0), theory)
        return free, np.concatenate([theta[:, None, :].astype(q.dtype), q], axis=1)
    q_abs = q.copy()
    q_abs[:, 0, :] += theta
    return dm, q_abs


def _base_force(manipulator, theory, dm, table, w, damped) -> np.ndarray:
    """K_free(omega) r / omega^2 on the arm's DOFs, shape (f, N): the generalised force of a
    unit angular acceleration of the ground (see the module docstring).

    Formulation: docs/FORMULATION.md (Q.6).
    """
    shoulder = manipulator.joints[0]
    if shoulder.is_rigid:
        free = dof_map(manipulator.with_joint_stiffness(1, 0.0), theory)
        if free.labels[1:] != dm.labels:  # pragma: no cover - a change of the DOF layout
            raise RuntimeError("the free-shoulder DOFs are not psi1(0) + the clamped arm's")
    else:
        free = dm
    k_free, _, _ = _assembled(free, table, w, damped)
    col = k_free[:, :, 0] / free.scale[None, :] / free.scale[0]
    if not shoulder.is_rigid:
        col[:, 0] -= float(shoulder.stiffness)  # the shoulder spring is not K_free's
        return col / (w**2)[:, None]
    return col[:, 1:] / (w**2)[:, None]
