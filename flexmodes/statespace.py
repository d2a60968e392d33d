"""Reduced-order state-space models from modal models, and posture-dependent tables.

With N modes of a :class:`~flexmodes.modal.ModalModel` (natural frequencies omega_j, damping
ratios zeta_j, input gains b_j, output gains c_j) and the state x = (eta, eta'):

    A = [[0, I], [-Omega^2, -2 Z Omega]],   B = [[0], [b^T]],
    C = [c^T, 0] (displacement-type outputs), D = R (the static correction, or 0),
    C = [-c^T Omega^2, -c^T 2 Z Omega], D = c^T b^T (acceleration outputs).

An acceleration output has no static correction here (it would need D s^2, not a proper
system); its frequency response from :meth:`ModalModel.frequency_response` has one.

A posture table (:func:`posture_table`) builds one model per posture with the modes tracked
from posture to posture by the MAC of their local shapes (so that state k is the same
physical mode everywhere, even where frequencies cross) and each mode's sign chosen so that
its shape correlates positively with its predecessor's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from flexmodes.modal import FrequencyResponse, ModalModel, check_grid, modal_data, modal_model
from flexmodes.model import Manipulator, Theory


@dataclass(frozen=True, eq=False)
class StateSpace:
    """x' = A x + B u, y = C x + D u (SI units of the channels, time in s).

    Attributes
    ----------
    A : ndarray, shape (2N, 2N)
    B : ndarray, shape (2N, n_in)
    C : ndarray, shape (n_out, 2N)
    D : ndarray, shape (n_out, n_in)
    inputs, outputs : tuple of channels
    omega, damping : ndarray, shape (N,)
    state_names, input_names, output_names : tuple of str
    details : Mapping
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple
    outputs: tuple
    omega: np.ndarray
    damping: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    details: Mapping[str, Any] = field(default_factory=dict)

    def frequency_response(self, omega: Sequence[float] | np.ndarray) -> FrequencyResponse:
        """C (i omega I - A)^{-1} B + D on ``omega`` (rad/s)."""
        w = check_grid(omega)
        eye = np.eye(self.A.shape[0])
        res = np.linalg.solve(1j * w[:, None, None] * eye - self.A, self.B.astype(complex))
        h = self.C @ res + self.D
        return FrequencyResponse(
            omega=w,
            H=h,
            inputs=self.inputs,
            outputs=self.outputs,
            solver=str(self.details.get("solver", "")),
            method="state space",
        )

    def to_control(self):
        """The model as a python-control ``StateSpace`` (the ``flexmodes[control]`` extra)."""
        try:
            import control
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise ImportError(
                "python-control is not installed: pip install 'flexmodes[control]'"
            ) from exc
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            states=list(self.state_names),
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays for .npz and .mat files."""
        return {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "omega": self.omega,
            "damping": self.damping,
            "input_names": np.array(self.input_names),
            "output_names": np.array(self.output_names),
            "state_names": np.array(self.state_names),
        }


def state_space(model: ModalModel) -> StateSpace:
    """The (A, B, C, D) model of a :class:`~flexmodes.modal.ModalModel`:
    docs/FORMULATION.md (Q.5).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from flexmodes.channels import PointForce, PointMotion
    >>> from flexmodes.modal import modal_model
    >>> from flexmodes.statespace import state_space
    >>> model = modal_model(
    ...     arm, modes=2, inputs=[PointForce(2, "y")], outputs=[PointMotion(2, "y")], damping=0.02
    ... )
    >>> ss = state_space(model)
    >>> ss.A.shape, ss.B.shape, ss.C.shape, ss.D.shape
    ((4, 4), (4, 1), (1, 4), (1, 1))
    >>> poles = np.linalg.eigvals(ss.A)
    >>> print(np.round(np.sort(np.abs(poles))[::2] / (2 * np.pi), 3))  # |pole| = omega_j
    [ 8.381 52.5  ]
    """
    n = model.n_modes
    w, z = model.omega, model.damping
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.diag(w**2)
    a[n:, n:] = -np.diag(2.0 * z * w)
    b = np.vstack([np.zeros((n, len(model.inputs))), model.input_gain])
    c = np.zeros((len(model.outputs), 2 * n))
    d = np.zeros((len(model.outputs), len(model.inputs)))
    acc = model.acceleration_outputs
    ct = model.output_gain.T  # (n_out, N)
    c[~acc, :n] = ct[~acc]
    c[acc, :n] = -ct[acc] * w**2
    c[acc, n:] = -ct[acc] * 2.0 * z * w
    d[acc] = ct[acc] @ model.input_gain
    if model.residual is not None:
        d[~acc] += model.residual[~acc]
    names = tuple(f"eta{j + 1}" for j in range(n)) + tuple(f"deta{j + 1}" for j in range(n))
    return StateSpace(
        A=a,
        B=b,
        C=c,
        D=d,
        inputs=model.inputs,
        outputs=model.outputs,
        omega=model.omega,
        damping=model.damping,
        state_names=names,
        input_names=tuple(i.label for i in model.inputs),
        output_names=tuple(o.label for o in model.outputs),
        details={
            "solver": model.solver,
            "theory": model.theory,
            "static_correction": model.residual is not None,
            **dict(model.details),
        },
    )


def mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC_ij = (a_i . b_j)^2 / ((a_i . a_i)(b_j . b_j)) of real shapes a (m, P), b (k, P):
    docs/FORMULATION.md (M.1)."""
    num = (a @ b.T) ** 2
    den = np.einsum("ip,ip->i", a, a)[:, None] * np.einsum("jp,jp->j", b, b)[None, :]
    return num / np.where(den > 0, den, 1.0)


@dataclass(frozen=True, eq=False)
class PostureTable:
    """State-space models over a grid of postures, modes tracked by MAC.

    Attributes
    ----------
    angles_deg : ndarray, shape (P, n - 1)
        theta_2 ... theta_n of each posture.
    models : tuple of StateSpace
    order : ndarray of int, shape (P, N)
        order[p, k]: which of posture p's modes (by ascending frequency) is tracked mode k.
    mac : ndarray, shape (P, N)
        MAC of each tracked mode with its predecessor (1 for the first posture).
    """

    angles_deg: np.ndarray
    models: tuple[StateSpace, ...]
    order: np.ndarray
    mac: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        """Stacked arrays (P, ...) for .npz and .mat files."""
        first = self.models[0]
        return {
            "angles_deg": self.angles_deg,
            "A": np.stack([m.A for m in self.models]),
            "B": np.stack([m.B for m in self.models]),
            "C": np.stack([m.C for m in self.models]),
            "D": np.stack([m.D for m in self.models]),
            "omega": np.stack([m.omega for m in self.models]),
            "order": self.order,
            "mac": self.mac,
            "input_names": np.array(first.input_names),
            "output_names": np.array(first.output_names),
        }


def _permuted(model: ModalModel, perm: np.ndarray, sign: np.ndarray) -> ModalModel:
    return replace(
        model,
        omega=model.omega[perm],
        damping=model.damping[perm],
        input_gain=model.input_gain[perm] * sign[:, None],
        output_gain=model.output_gain[perm] * sign[:, None],
    )


def posture_table(
    manipulator: Manipulator,
    angles_deg: np.ndarray,
    *,
    modes: int,
    inputs,
    outputs,
    solver: str = "analytic",
    theory: Theory = "timoshenko",
    damping: float | Sequence[float] = 0.0,
    static_correction: bool = False,
    elements: int | None = None,
) -> PostureTable:
    """One state-space model per posture, with modes tracked by MAC (see the module).

    Parameters
    ----------
    manipulator : Manipulator
    angles_deg : array_like, shape (P, n - 1)
        theta_2 ... theta_n of each posture, degrees, in the order to be tracked (neighbours
        close enough that a mode's shape changes little between them).
    modes, inputs, outputs, solver, theory, damping, static_correction, elements
        As :func:`flexmodes.modal.modal_model`.
    """
    a = np.asarray(angles_deg, dtype=float)
    if a.ndim != 2 or a.shape[1] != manipulator.n_links - 1 or a.shape[0] == 0:
        raise ValueError(
            f"angles_deg must have shape (P, {manipulator.n_links - 1}); got {a.shape}"
        )
    models, orders, macs = [], [], []
    prev = None
    for row in a:
        arm = manipulator.with_angles(row.tolist()) if manipulator.n_links > 1 else manipulator
        mm = modal_model(
            arm,
            solver=solver,
            theory=theory,
            modes=modes,
            inputs=inputs,
            outputs=outputs,
            damping=damping,
            static_correction=static_correction,
            elements=elements,
        )
        md = modal_data(arm, solver=solver, theory=theory, modes=modes, elements=elements)
        shapes = np.concatenate([md.u.reshape(modes, -1), md.v.reshape(modes, -1)], axis=1)
        if prev is None:
            perm = np.arange(modes)
            sign = np.ones(modes)
            best = np.ones(modes)
        else:
            m = mac(prev, shapes)
            _, perm = linear_sum_assignment(-m)
            best = m[np.arange(modes), perm]
            sign = np.sign(np.einsum("kp,kp->k", prev, shapes[perm]))
            sign[sign == 0] = 1.0
        shapes = shapes[perm] * sign[:, None]
        prev = shapes
        models.append(state_space(_permuted(mm, perm, sign)))
        orders.append(perm)
        macs.append(best)
    return PostureTable(
        angles_deg=a, models=tuple(models), order=np.array(orders), mac=np.array(macs)
    )
