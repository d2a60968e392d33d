"""Modal models: complete normalised modes, modal superposition and frequency responses.

The solver-independent half of docs/MODAL_MODELS.md. Each solver (the exact dynamic
stiffness in ``analytic``, the beam elements in ``fem``, the exudyn model) fills the same
records:

- :class:`ModalData`: per mode the local axial and transverse displacement and the section
  rotation at the common stations, the relative rotation of every joint, the internal forces,
  the modal mass and stiffness and the participation in a base rotation, for mass-normalised
  modes (phi^T M phi = 1) with the sign convention of :func:`flexmodes.results.shape_scale`.
- :class:`ModalModel`: the modal gains of chosen inputs and outputs
  (:mod:`flexmodes.channels`), from which :meth:`ModalModel.frequency_response` superposes
  N modes, with modal damping and an optional static correction, and
  :func:`flexmodes.statespace.state_space` builds (A, B, C, D).
- :class:`FrequencyResponse`: a receptance matrix on a frequency grid, from any of them (the
  exact one from the dynamic stiffness matrix itself: :func:`exact_frequency_response`).

The solver packages are imported only when asked for (as in :mod:`flexmodes.solvers`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType, ModuleType
from typing import Any

import numpy as np

from flexmodes.channels import (
    BaseRotation,
    Input,
    Output,
    PointMotion,
    check_channels,
)
from flexmodes.errors import SolverError
from flexmodes.model import Manipulator, Theory, check_theory, stations
from flexmodes.results import SOLVERS, shape_scale

#: The static correction is the solver's own response at RESIDUAL_FRACTION times the first
#: elastic frequency (0 when the model has no rigid-body mode and no base input) minus the
#: kept modes' share there. Taken there, and not at 0, because a pin's rigid-body mode and a
#: base input are singular at 0; the truncated modes' quasi-static share then differs from its
#: value at 0 by at most RESIDUAL_FRACTION^2 (omega_1 / omega_{N+1})^2, relative.
RESIDUAL_FRACTION = 1e-3


def _frozen(a: Any, dtype=float) -> np.ndarray:
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class ModalData:
    """Complete, mass-normalised modes of one manipulator from one solver.

    Shapes are mass-normalised (the kinetic-energy form of the links and bodies of each mode
    is 1: int rho S (U^2 + V^2) + rho I Psi^2 dx + sum M |u|^2 + J Psi^2 = 1,
    docs/FORMULATION.md (Q.1)) and signed like
    every shape flexmodes reports: the component of largest absolute value of the mode's
    global displacements at the stations is positive (:func:`flexmodes.results.shape_scale`).
    Units of a mass-normalised displacement: m / sqrt(kg) (rad / sqrt(kg) for rotations).

    Attributes
    ----------
    case, solver, theory : str
    angles_deg : tuple of float
    omega : ndarray, shape (m,)
        Circular natural frequencies, rad/s.
    x : ndarray, shape (n, P)
        Local abscissae of the stations (P = 21), m.
    absolute_angles : ndarray, shape (n,)
        phi_i of each link, rad.
    u, v, psi : ndarray, shape (m, n, P)
        Axial and transverse displacement in the link frame and section rotation (the slope
        V' for the Euler-Bernoulli theories) at the stations.
    axial_force, shear_force, bending_moment : ndarray, shape (m, n, P)
        N = E S U', T = k G S (V' - Psi) (= -M' - omega^2 rho I Psi), M = E I Psi' at the
        stations, N, N, N m (per sqrt(kg)); NaN where a solver cannot give one (the axial
        force of an inextensible link, a constraint reaction, in fem).
    joint_rotation : ndarray, shape (m, n)
        Relative rotation Psi_after - Psi_before of each joint (joint 1: against the ground),
        exactly 0 for rigid joints.
    modal_mass : ndarray, shape (m,)
        Modal mass of the mode scaled to a largest displacement magnitude of 1 m at the
        stations (the shapes of :class:`~flexmodes.results.ModalResult`), kg.
    participation : ndarray, shape (m,)
        Gamma_j = phi_j^T M r for a rigid rotation r of the whole arm about O_1 (a base
        rotation input), kg^(1/2) m; docs/FORMULATION.md (Q.3).
    rigid_inertia : float
        r^T M r: the rotary inertia of links and bodies about O_1, kg m^2 (the sum of all
        modes' effective inertias when the shoulder is clamped).
    axial_stiffness, bending_stiffness, half_depth : ndarray, shape (n,)
        E S (N), E I (N m^2) and half the section depth (m) of each link, for strains.
    details : Mapping
    """

    case: str
    solver: str
    theory: str
    angles_deg: tuple[float, ...]
    omega: np.ndarray
    x: np.ndarray
    absolute_angles: np.ndarray
    u: np.ndarray
    v: np.ndarray
    psi: np.ndarray
    axial_force: np.ndarray
    shear_force: np.ndarray
    bending_moment: np.ndarray
    joint_rotation: np.ndarray
    modal_mass: np.ndarray
    participation: np.ndarray
    rigid_inertia: float
    axial_stiffness: np.ndarray
    bending_stiffness: np.ndarray
    half_depth: np.ndarray
    details: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.omega.size)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """omega / (2 pi), Hz, shape (m,)."""
        return self.omega / (2.0 * math.pi)

    @property
    def modal_stiffness(self) -> np.ndarray:
        """omega^2 times :attr:`modal_mass`, N/m (same normalisation), shape (m,)."""
        return self.omega**2 * self.modal_mass

    @property
    def effective_inertia(self) -> np.ndarray:
        """Gamma_j^2: each mode's effective rotary inertia for a base rotation, kg m^2."""
        return self.participation**2

    @property
    def global_displacement(self) -> np.ndarray:
        """Global (x, y) displacement at the stations, shape (m, n P, 2), mass-normalised."""
        c = np.cos(self.absolute_angles)[:, None]
        s = np.sin(self.absolute_angles)[:, None]
        out = np.stack([self.u * c - self.v * s, self.u * s + self.v * c], axis=-1)
        return out.reshape(self.n_modes, -1, 2)

    def strain(self, fibre: float | np.ndarray | None = None) -> np.ndarray:
        """Modal axial strain eps = N / (E S) - y M / (E I) at the stations, shape (m, n, P).

        Parameters
        ----------
        fibre : float or ndarray of shape (n,), optional
            Distance y of the fibre from the neutral axis along the local transverse axis, m;
            default half the section depth (the fibre on the +V side). The axial part is 0
            where the axial force is unknown or the link inextensible.
        """
        y = self.half_depth if fibre is None else np.broadcast_to(fibre, self.half_depth.shape)
        axial = np.nan_to_num(self.axial_force) / self.axial_stiffness[None, :, None]
        return (
            axial - y[None, :, None] * self.bending_moment / self.bending_stiffness[None, :, None]
        )

    def to_dict(self) -> dict[str, Any]:
        """The ``modal`` object of a ``flexmodes.result/2`` document (docs/CASE_FORMAT.md)."""
        from flexmodes.results import _jsonable

        modes = []
        for j in range(self.n_modes):
            modes.append(
                {
                    "frequency_hz": float(self.frequencies_hz[j]),
                    "modal_mass_kg": float(self.modal_mass[j]),
                    "modal_stiffness_n_per_m": float(self.modal_stiffness[j]),
                    "participation": float(self.participation[j]),
                    "effective_inertia_kg_m2": float(self.effective_inertia[j]),
                    "joint_rotation": _jsonable(self.joint_rotation[j]),
                    "u": _jsonable(self.u[j]),
                    "v": _jsonable(self.v[j]),
                    "psi": _jsonable(self.psi[j]),
                    "axial_force": _jsonable(self.axial_force[j]),
                    "shear_force": _jsonable(self.shear_force[j]),
                    "bending_moment": _jsonable(self.bending_moment[j]),
                }
            )
        return {
            "normalisation": "mass (phi^T M phi = 1); modal_mass for unit largest displacement",
            "sign": "largest-magnitude component of the global displacements positive",
            "stations_x": _jsonable(self.x),
            "rigid_inertia_kg_m2": float(self.rigid_inertia),
            "axial_stiffness_n": _jsonable(self.axial_stiffness),
            "bending_stiffness_n_m2": _jsonable(self.bending_stiffness),
            "half_depth_m": _jsonable(self.half_depth),
            "modes": modes,
        }


def modal_from_dict(doc: Mapping[str, Any]) -> ModalData:
    """The :class:`ModalData` of a ``flexmodes.result/2`` document (JSON nulls become NaN)."""
    if doc.get("schema") != "flexmodes.result/2" or "modal" not in doc:
        raise ValueError("not a flexmodes.result/2 document with a 'modal' object")
    mo = doc["modal"]

    def arr(v: Any) -> np.ndarray:
        return np.array(v, dtype=float)  # None -> nan

    modes = mo["modes"]

    def stack(name: str) -> np.ndarray:
        return _frozen(np.array([arr(m[name]) for m in modes]))

    angles = np.radians(np.asarray(doc["angles_deg"], dtype=float))
    return ModalData(
        case=doc["case"],
        solver=doc["solver"],
        theory=doc["theory"],
        angles_deg=tuple(doc["angles_deg"]),
        omega=_frozen([2.0 * math.pi * m["frequency_hz"] for m in modes]),
        x=_frozen(arr(mo["stations_x"])),
        absolute_angles=_frozen(np.cumsum(angles)),
        u=stack("u"),
        v=stack("v"),
        psi=stack("psi"),
        axial_force=stack("axial_force"),
        shear_force=stack("shear_force"),
        bending_moment=stack("bending_moment"),
        joint_rotation=stack("joint_rotation"),
        modal_mass=_frozen([m["modal_mass_kg"] for m in modes]),
        participation=_frozen([m["participation"] for m in modes]),
        rigid_inertia=float(mo["rigid_inertia_kg_m2"]),
        axial_stiffness=_frozen(arr(mo["axial_stiffness_n"])),
        bending_stiffness=_frozen(arr(mo["bending_stiffness_n_m2"])),
        half_depth=_frozen(arr(mo["half_depth_m"])),
    )


def convention_signs(manipulator: Manipulator, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """+1 or -1 per mode: what makes modes with local displacements u, v (m, n, P) at the
    stations follow the sign convention (:func:`flexmodes.results.shape_scale`)."""
    st = stations(manipulator)
    return np.sign(shape_scale(st.to_global(np.asarray(u, float), np.asarray(v, float))))


def make_modal_data(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: str,
    omega: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    psi: np.ndarray,
    axial_force: np.ndarray,
    shear_force: np.ndarray,
    bending_moment: np.ndarray,
    joint_rotation: np.ndarray,
    participation: np.ndarray,
    rigid_inertia: float,
    details: Mapping[str, Any] | None = None,
) -> ModalData:
    """A :class:`ModalData` from mass-normalised fields of either sign.

    Each mode (all its fields and its participation) is multiplied by +1 or -1 to follow the
    sign convention, and its modal mass follows from the largest displacement magnitude at
    the stations (m_j = 1 / max |u|^2 of the mass-normalised mode). Arrays as in
    :class:`ModalData`.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    check_theory(theory)
    st = stations(manipulator)
    u, v = np.asarray(u, float), np.asarray(v, float)
    scale = shape_scale(st.to_global(u, v))  # unit largest magnitude, with the sign
    sign = np.sign(scale)

    def signed(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, float)
        return _frozen(a * sign.reshape(-1, *([1] * (a.ndim - 1))))

    links = manipulator.links
    return ModalData(
        case=manipulator.name,
        solver=solver,
        theory=theory,
        angles_deg=manipulator.angles_deg,
        omega=_frozen(omega),
        x=_frozen(st.x),
        absolute_angles=_frozen(st.absolute_angles),
        u=signed(u),
        v=signed(v),
        psi=signed(psi),
        axial_force=signed(axial_force),
        shear_force=signed(shear_force),
        bending_moment=signed(bending_moment),
        joint_rotation=signed(joint_rotation),
        modal_mass=_frozen(scale**2),
        participation=signed(participation),
        rigid_inertia=float(rigid_inertia),
        axial_stiffness=_frozen([link.ES for link in links]),
        bending_stiffness=_frozen([link.EI for link in links]),
        half_depth=_frozen([0.5 * float(link.section.depth) for link in links]),
        details=MappingProxyType(dict(details or {})),
    )


# --------------------------------------------------------------------------------------------
# Frequency responses
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """A frequency response matrix on a grid.

    Attributes
    ----------
    omega : ndarray, shape (f,)
        Circular frequencies, rad/s.
    H : ndarray of complex, shape (f, n_out, n_in)
        Output per unit input (units of each output over each input's, see
        :mod:`flexmodes.channels`).
    inputs, outputs : tuple
    solver : str
    method : str
        ``"dynamic stiffness"``, ``"modal superposition (N modes)"`` (``" + static
        correction"``), or ``"time domain"``.
    details : Mapping
    """

    omega: np.ndarray
    H: np.ndarray
    inputs: tuple[Input, ...]
    outputs: tuple[Output, ...]
    solver: str
    method: str
    details: Mapping[str, Any] = field(default_factory=dict)

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2.0 * math.pi)

    def pair(self, output: Output, input: Input) -> np.ndarray:
        """The response of one output to one input, shape (f,)."""
        return self.H[:, self.outputs.index(output), self.inputs.index(input)]


def check_grid(omega: Sequence[float] | np.ndarray) -> np.ndarray:
    """``omega`` as a finite 1-D array of circular frequencies >= 0, else ValueError."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("omega must be a non-empty 1-D array of finite values >= 0 (rad/s)")
    return w


def exact_frequency_response(
    manipulator: Manipulator,
    *,
    theory: Theory = "timoshenko",
    inputs: Sequence[Input],
    outputs: Sequence[Output],
    omega: Sequence[float] | np.ndarray,
    loss_factor: float | Sequence[float] = 0.0,
) -> FrequencyResponse:
    """The exact receptances from the dynamic stiffness matrix (no modal truncation),
    docs/FORMULATION.md (Q.6).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    inputs, outputs : sequence of channels
        Of :mod:`flexmodes.channels` (forces, torques, base rotation; displacements,
        accelerations, joint angles, strains).
    omega : array_like, shape (f,)
        Circular frequencies, rad/s.
    loss_factor : float or sequence of float
        Structural loss factor eta of every link, or one per link: complex moduli
        E (1 + i eta), G (1 + i eta).

    Returns
    -------
    FrequencyResponse
        ``H`` of shape (f, outputs, inputs), complex, in the channels' units.

    See Also
    --------
    analytic.frf.frequency_response : the computation.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))

    The static tip compliance of a cantilever is L^3 / (3 E I):

    >>> from flexmodes.channels import PointForce, PointMotion
    >>> from flexmodes.modal import exact_frequency_response
    >>> tip = 2  # the point O_2: the free end of the one link
    >>> frf = exact_frequency_response(
    ...     arm, theory="euler-bernoulli", inputs=[PointForce(tip, "y")],
    ...     outputs=[PointMotion(tip, "y")], omega=[1e-3],
    ... )
    >>> frf.H.shape  # (frequencies, outputs, inputs), complex, m/N here
    (1, 1, 1)
    >>> print(f"{frf.H[0, 0, 0].real * 3 * link.EI / link.length**3:.6f}")
    1.000000
    """
    import analytic.frf

    return analytic.frf.frequency_response(
        manipulator,
        theory=theory,
        inputs=tuple(inputs),
        outputs=tuple(outputs),
        omega=omega,
        loss_factor=loss_factor,
    )


# --------------------------------------------------------------------------------------------
# Modal models
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ModalModel:
    """N modes with the gains of chosen inputs and outputs.

    The modal coordinates eta_j obey eta_j'' + 2 zeta_j omega_j eta_j' + omega_j^2 eta_j =
    sum_k input_gain[j, k] u_k, and an output is y_l = sum_j output_gain[j, l] eta_j (its
    acceleration for an acceleration output) plus, with the static correction,
    sum_k residual[l, k] u_k.

    Attributes
    ----------
    manipulator : Manipulator
    solver, theory : str
    inputs, outputs : tuple
    omega : ndarray, shape (N,)
        rad/s (0 for rigid-body modes).
    damping : ndarray, shape (N,)
        Modal damping ratios zeta_j.
    input_gain : ndarray, shape (N, n_in)
        phi_j^T f_k: the generalised force of a unit input on mass-normalised mode j (for a
        base input -Gamma_j).
    output_gain : ndarray, shape (N, n_out)
        The output of mass-normalised mode j (the displacement of the point for an
        acceleration output).
    residual : ndarray, shape (n_out, n_in), or None
        The static correction: the quasi-static response of the modes left out, in
        displacement terms (see :data:`RESIDUAL_FRACTION`).
    details : Mapping
    """

    manipulator: Manipulator
    solver: str
    theory: Theory
    inputs: tuple[Input, ...]
    outputs: tuple[Output, ...]
    omega: np.ndarray
    damping: np.ndarray
    input_gain: np.ndarray
    output_gain: np.ndarray
    residual: np.ndarray | None = None
    details: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.omega.size)

    @property
    def acceleration_outputs(self) -> np.ndarray:
        """Which outputs are accelerations, shape (n_out,) of bool."""
        return np.array(
            [isinstance(o, PointMotion) and o.kind == "acceleration" for o in self.outputs],
            dtype=bool,
        )

    def frequency_response(self, omega: Sequence[float] | np.ndarray) -> FrequencyResponse:
        """Modal superposition on ``omega`` (rad/s, shape (f,)).

        H(omega) = sum_j c_j b_j^T / (omega_j^2 - omega^2 + 2 i zeta_j omega_j omega) + R, times
        -omega^2 for acceleration outputs (the residual R too): docs/FORMULATION.md (Q.4).
        """
        w = check_grid(omega)
        den = (
            self.omega[None, :] ** 2 - w[:, None] ** 2 + 2j * self.damping * self.omega * w[:, None]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.einsum("jl,jk,fj->flk", self.output_gain, self.input_gain, 1.0 / den)
        if self.residual is not None:
            h = h + self.residual[None]
        acc = self.acceleration_outputs
        h[:, acc, :] *= -(w**2)[:, None, None]
        method = f"modal superposition ({self.n_modes} modes)"
        if self.residual is not None:
            method += " + static correction"
        return FrequencyResponse(
            omega=_frozen(w),
            H=_frozen(h, complex),
            inputs=self.inputs,
            outputs=self.outputs,
            solver=self.solver,
            method=method,
            details={"modes": self.n_modes, "damping": self.damping.tolist()},
        )


def _damping_array(damping: float | Sequence[float], n: int) -> np.ndarray:
    z = np.asarray(damping, dtype=float)
    if z.ndim == 0:
        z = np.full(n, float(z))
    if z.shape != (n,) or not np.all(np.isfinite(z)) or np.any(z < 0):
        raise ValueError(
            f"damping must be a ratio >= 0 or one per mode ({n}); got {np.asarray(damping)!r}"
        )
    return z


def _solver_module(solver: str) -> ModuleType:
    if solver == "analytic":
        import analytic.modal

        return analytic.modal
    if solver == "fem":
        import fem.modal_data

        return fem.modal_data
    if solver == "exudyn":
        try:
            from fem import exudyn_model
        except ImportError as exc:
            raise SolverError("exudyn", f"the exudyn model cannot be imported ({exc})") from None
        return exudyn_model
    raise ValueError(f"solver must be one of {', '.join(SOLVERS)}; got {solver!r}")


def modal_data(
    manipulator: Manipulator,
    *,
    solver: str = "analytic",
    theory: Theory = "timoshenko",
    modes: int = 10,
    elements: int | None = None,
) -> ModalData:
    """Complete mass-normalised modes of ``manipulator`` from ``solver``.

    Parameters
    ----------
    manipulator : Manipulator
    solver : {"analytic", "fem", "exudyn"}
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        The lowest ``modes`` modes, >= 1.
    elements : int, optional
        Elements per link (fem, exudyn) as in :func:`flexmodes.solvers.solve`.

    Returns
    -------
    ModalData
        Shapes, rotations, internal forces, modal masses and participation (see the class).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))

    Every mode of an Euler-Bernoulli cantilever scaled to a unit tip deflection has the modal
    mass m / 4 (m the beam's mass):

    >>> from flexmodes.modal import modal_data
    >>> md = modal_data(arm, solver="analytic", theory="euler-bernoulli", modes=3)
    >>> md.modal_mass / (link.mass / 4)
    array([1., 1., 1.])
    >>> md.bending_moment.shape  # (modes, links, stations), N m for mass-normalised shapes
    (3, 1, 21)
    """
    check_theory(theory)
    mod = _solver_module(solver)
    kwargs = {} if elements is None else {"elements": elements}
    return mod.modal_data(manipulator, theory=theory, modes=modes, **kwargs)


def modal_model(
    manipulator: Manipulator,
    *,
    solver: str = "analytic",
    theory: Theory = "timoshenko",
    modes: int = 10,
    inputs: Sequence[Input],
    outputs: Sequence[Output],
    damping: float | Sequence[float] = 0.0,
    static_correction: bool = False,
    elements: int | None = None,
) -> ModalModel:
    """The modal model of ``modes`` modes of ``solver`` for ``inputs`` and ``outputs``.

    Parameters
    ----------
    manipulator : Manipulator
    solver : {"analytic", "fem", "exudyn"}
    theory : str
    modes : int
        N, the modes kept (rigid-body modes included).
    inputs, outputs : sequence of channels (:mod:`flexmodes.channels`)
    damping : float or sequence of float
        Modal damping ratio of every mode, or one per mode.
    static_correction : bool
        Add the quasi-static response of the modes left out (:data:`RESIDUAL_FRACTION`).
    elements : int, optional
        fem and exudyn mesh.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from flexmodes.channels import PointForce, PointMotion
    >>> from flexmodes.modal import modal_model
    >>> force, tip = [PointForce(2, "y")], [PointMotion(2, "y")]
    >>> model = modal_model(arm, modes=3, inputs=force, outputs=tip, damping=0.01)
    >>> print(np.round(model.omega / (2 * np.pi), 3))  # Hz (Timoshenko, the default theory)
    [  8.381  52.5   146.889]
    >>> model.frequency_response([0.0]).H.shape
    (1, 1, 1)
    """
    check_theory(theory)
    inputs, outputs = tuple(inputs), tuple(outputs)
    check_channels(manipulator, inputs, outputs)
    mod = _solver_module(solver)
    kwargs = {} if elements is None else {"elements": elements}
    omega, b, c = mod.modal_gains(
        manipulator, theory=theory, modes=modes, inputs=inputs, outputs=outputs, **kwargs
    )
    residual = None
    details: dict[str, Any] = {}
    if static_correction:
        elastic = omega[omega > 0]
        if elastic.size == 0:
            raise ValueError("a static correction needs at least one elastic mode among the kept")
        needs_shift = manipulator.n_pins > 0 or any(isinstance(i, BaseRotation) for i in inputs)
        w_r = RESIDUAL_FRACTION * float(elastic[0]) if needs_shift else 0.0
        full = mod.static_response(
            manipulator, theory=theory, inputs=inputs, outputs=outputs, omega=w_r, **kwargs
        )
        kept = np.einsum("jl,jk,j->lk", c, b, 1.0 / (omega**2 - w_r**2))
        residual = _frozen(full - kept)
        details["residual_omega"] = w_r
    return ModalModel(
        manipulator=manipulator,
        solver=solver,
        theory=theory,
        inputs=inputs,
        outputs=outputs,
        omega=_frozen(omega),
        damping=_frozen(_damping_array(damping, omega.size)),
        input_gain=_frozen(b),
        output_gain=_frozen(c),
        residual=residual,
        details=details,
    )
