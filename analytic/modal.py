"""Complete exact modes: mass normalisation, internal forces, joint rotations, participation.

The exact modes of :func:`analytic.natural_modes` are the basis coefficients of every link's
fields (:func:`analytic.member.basis.basis_states`); every modal quantity follows from the fields
U, V, Psi, N, T, M themselves, with no discretisation:

- the kinetic-energy form int rho S (U^2 + V^2) + rho I Psi^2 dx + sum_i M_i |u(O_{i+1})|^2
  + J_i Psi_i(L)^2 by the composite Gauss rule of :func:`analytic.shapes.link_rule`, exact to
  rounding for the fields, gives the mass normalisation;
- the internal forces are the states N, T, M of the exact fields;
- the participation in a base rotation is the same form against the rigid rotation about O_1
  (U_r, V_r) = (e_i, n_i) . (-Y, X) at the global position (X, Y) of each point, Psi_r = 1.

The strain energy int N^2 / (E S) + M^2 / (E I) + T^2 / (k G S) dx + sum k_T dpsi^2 of a
mass-normalised mode equals omega^2 (the virial theorem of a conservative system); its
relative departure is reported as ``details["energy_balance"]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analytic import natural_modes
from analytic.member.basis import basis_states
from analytic.member.constants import PSI, M, N, T, U, V, member_table
from analytic.request import DEFAULT_RTOL
from analytic.shapes import link_rule
from flexmodes.blas import one_blas_thread
from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
)
from flexmodes.modal import ModalData, make_modal_data
from flexmodes.model import Manipulator, stations
from flexmodes.results import shape_scale


@dataclass(frozen=True)
class NormalisedModes:
    """Exact modes scaled to unit modal mass, with the reporting sign convention.

    Attributes
    ----------
    omega : ndarray, shape (m,)
        rad/s.
    coefficients : ndarray, shape (m, n, 6)
        Basis coefficients of each link, mass-normalised.
    table : MemberTable
    details : dict
        Of :func:`analytic.natural_modes`, with ``energy_balance`` (m,).
    """

    omega: np.ndarray
    coefficients: np.ndarray
    table: object
    details: dict


def fields_at(modes: NormalisedModes, x: np.ndarray) -> np.ndarray:
    """States (U, V, Psi, N, T, M) of every mode at abscissae ``x`` (n, p) of each link,
    shape (m, n, p, 6)."""
    states = basis_states(modes.table, modes.omega, np.asarray(x, float)).states
    return np.einsum("mnpsb,mnb->mnps", states, modes.coefficients)


def _rigid_rotation(manipulator: Manipulator, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local (U_r, V_r) of a unit rigid rotation about O_1 at abscissae x (n, p), and the
    squared distance |O_1 P|^2 of each point, both (n, p)."""
    phi = manipulator.absolute_angles
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    origin = manipulator.joint_positions[:-1]
    px = origin[:, 0:1] + x * c
    py = origin[:, 1:2] + x * s
    return np.stack([-c * py + s * px, s * py + c * px]), px**2 + py**2


def normalised_modes(
    manipulator: Manipulator, *, theory: str, modes: int, rtol: float = DEFAULT_RTOL
) -> NormalisedModes:
    """The ``modes`` lowest exact modes, mass-normalised and signed (see the module)."""
    found = natural_modes(manipulator, theory=theory, modes=modes, rtol=rtol)
    table = member_table(manipulator.links, theory)
    with one_blas_thread():
        raw = NormalisedModes(found.omega, found.coefficients, table, dict(found.details))
        mass = _kinetic(manipulator, raw)
        coef = found.coefficients / np.sqrt(mass)[:, None, None]
        st = stations(manipulator)
        unit = NormalisedModes(found.omega, coef, table, raw.details)
        f = fields_at(unit, st.x)
        sign = np.sign(shape_scale(st.to_global(f[..., U], f[..., V])))
        coef = coef * sign[:, None, None]
        out = NormalisedModes(found.omega, coef, table, raw.details)
        out.details["energy_balance"] = _energy_balance(manipulator, out).tolist()
    return out


def rule_fields(manipulator: Manipulator, modes: NormalisedModes):
    table = modes.table
    xq, wq = link_rule(table, float(np.max(modes.omega, initial=0.0)))
    ends = np.stack([np.zeros(table.n), table.L], axis=1)
    f = fields_at(modes, np.concatenate([xq, ends], axis=1))
    return xq, wq, f[:, :, :-2], f[:, :, -2], f[:, :, -1]


def _kinetic(manipulator: Manipulator, modes: NormalisedModes) -> np.ndarray:
    """The kinetic-energy form phi^T M phi of each mode, shape (m,).

    Formulation: docs/FORMULATION.md (Q.1).
    """
    table = modes.table
    _, w, inner, _, tip = rule_fields(manipulator, modes)
    dens = table.rhoS[:, None] * (inner[..., U] ** 2 + inner[..., V] ** 2)
    dens = dens + table.rhoI[:, None] * inner[..., PSI] ** 2
    out = np.einsum("mnq,nq->m", dens, w)
    mass = np.array([link.tip_mass for link in manipulator.links])
    inertia = np.array([link.tip_inertia for link in manipulator.links])
    out += np.einsum("mn,n->m", tip[..., U] ** 2 + tip[..., V] ** 2, mass)
    out += np.einsum("mn,n->m", tip[..., PSI] ** 2, inertia)
    return out


def joint_rotation(manipulator: Manipulator, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Psi_i(0) - Psi_{i-1}(L) of every joint (m, n); exactly 0 at rigid joints."""
    before = np.concatenate([np.zeros((start.shape[0], 1)), end[:, :-1, PSI]], axis=1)
    rot = start[..., PSI] - before
    rigid = np.array([j.is_rigid for j in manipulator.joints])
    rot[:, rigid] = 0.0
    return rot


def _energy_balance(manipulator: Manipulator, modes: NormalisedModes) -> np.ndarray:
    """|2 U - omega^2| / max(omega^2, ...) of mass-normalised modes, shape (m,).

    Formulation: docs/FORMULATION.md (Q.2, S.1).
    """
    table = modes.table
    _, w, inner, start, end = rule_fields(manipulator, modes)
    dens = inner[..., M] ** 2 / table.EI[:, None]
    if table.timoshenko:
        dens = dens + inner[..., T] ** 2 / table.kGS[:, None]
    if not table.axially_rigid:
        dens = dens + inner[..., N] ** 2 / table.ES[:, None]
    strain = np.einsum("mnq,nq->m", dens, w)
    k = np.array([0.0 if j.stiffness is None else j.stiffness for j in manipulator.joints])
    strain += np.einsum("mn,n->m", joint_rotation(manipulator, start, end) ** 2, k)
    w2 = modes.omega**2
    ref = np.maximum(w2, np.abs(strain))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ref > 0, np.abs(strain - w2) / np.where(ref > 0, ref, 1.0), 0.0)


def modal_data(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    rtol: float = DEFAULT_RTOL,
) -> ModalData:
    """Complete exact modes of ``manipulator`` (:class:`flexmodes.modal.ModalData`).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        The ``modes`` lowest modes, rigid-body modes first.
    rtol : float
        Of the root refinement (:func:`analytic.solve`).
    """
    nm = normalised_modes(manipulator, theory=theory, modes=modes, rtol=rtol)
    st = stations(manipulator)
    with one_blas_thread():
        f = fields_at(nm, st.x)
        _, _, _, start, end = rule_fields(manipulator, nm)
        gamma = _participation(manipulator, nm)
        rigid = _rigid_inertia(manipulator, nm)
        rotation = joint_rotation(manipulator, start, end)
    return make_modal_data(
        manipulator,
        solver="analytic",
        theory=theory,
        omega=nm.omega,
        u=f[..., U],
        v=f[..., V],
        psi=f[..., PSI],
        axial_force=f[..., N],
        shear_force=f[..., T],
        bending_moment=f[..., M],
        joint_rotation=rotation,
        participation=gamma,
        rigid_inertia=rigid,
        details={"method": "exact dynamic stiffness", **_jsonable_details(nm.details)},
    )


def _jsonable_details(details: dict) -> dict:
    keep = ("multiplicity", "residual", "accuracy", "energy_balance", "rigid_body_modes")
    return {k: details[k] for k in keep if k in details}


# --------------------------------------------------------------------------------------------
# Gains of inputs and outputs (modal models)
# --------------------------------------------------------------------------------------------


def node_translations(manipulator: Manipulator, end: np.ndarray) -> np.ndarray:
    """Global translation of O_2 .. O_{n+1} from the states at x = L (m, n, 6), (m, n, 2)."""
    phi = manipulator.absolute_angles
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([end[..., U] * c - end[..., V] * s, end[..., U] * s + end[..., V] * c], -1)


def channel_gains(manipulator: Manipulator, modes: NormalisedModes, channels) -> np.ndarray:
    """The value of each input's generalised force or output on each mode, (m, k).

    Torque: the joint's relative rotation; force: the point's translation along the force;
    base rotation: -Gamma_j; joint angle, point motion: as the input counterparts; strain:
    N / (E S) - y M / (E I) at the link's abscissa (0 axial part when inextensible).
    """
    table = modes.table
    _, _, _, start, end = rule_fields(manipulator, modes)
    rotation = joint_rotation(manipulator, start, end)
    trans = node_translations(manipulator, end)
    out = np.zeros((modes.omega.size, len(channels)))
    gamma = None
    for k, ch in enumerate(channels):
        if isinstance(ch, JointTorque | JointAngle):
            out[:, k] = rotation[:, ch.joint - 1]
        elif isinstance(ch, PointForce | PointMotion):
            out[:, k] = trans[:, ch.point - 2, 0 if ch.direction == "x" else 1]
        elif isinstance(ch, BaseRotation):
            if gamma is None:
                gamma = _participation(manipulator, modes)
            out[:, k] = -gamma
        elif isinstance(ch, Strain):
            x = np.zeros((table.n, 1))
            x[ch.link - 1, 0] = ch.x
            f = fields_at(modes, x)[:, ch.link - 1, 0]
            i = ch.link - 1
            axial = 0.0 if table.axially_rigid else f[:, N] / table.ES[i]
            out[:, k] = axial - ch.fibre_of(manipulator) * f[:, M] / table.EI[i]
    return out


def _rigid_inertia(manipulator: Manipulator, modes: NormalisedModes) -> float:
    """r^T M r of the rigid rotation about O_1: rotary inertia of links and bodies, kg m^2."""
    table = modes.table
    xq, w = link_rule(table, 0.0)
    _, dist2 = _rigid_rotation(manipulator, xq)
    _, dist_l = _rigid_rotation(manipulator, table.L[:, None])
    mass = np.array([link.tip_mass for link in manipulator.links])
    inertia = np.array([link.tip_inertia for link in manipulator.links])
    links = np.sum(w * (table.rhoS[:, None] * dist2 + table.rhoI[:, None]))
    return float(links + np.sum(mass * dist_l[:, 0] + inertia))


def _participation(manipulator: Manipulator, modes: NormalisedModes) -> np.ndarray:
    """Gamma_j = phi_j^T M r for the rigid rotation r about O_1, shape (m,).

    Formulation: docs/FORMULATION.md (Q.3).
    """
    table = modes.table
    xq, w, inner, _, end = rule_fields(manipulator, modes)
    (ur, vr), _ = _rigid_rotation(manipulator, xq)
    dens = table.rhoS[:, None] * (inner[..., U] * ur + inner[..., V] * vr)
    gamma = np.einsum("mnq,nq->m", dens + table.rhoI[:, None] * inner[..., PSI], w)
    (ur_l, vr_l), _ = _rigid_rotation(manipulator, table.L[:, None])
    mass = np.array([link.tip_mass for link in manipulator.links])
    inertia = np.array([link.tip_inertia for link in manipulator.links])
    gamma += np.einsum("mn,n->m", end[..., U] * ur_l[:, 0] + end[..., V] * vr_l[:, 0], mass)
    return gamma + np.einsum("mn,n->m", end[..., PSI], inertia)


def modal_gains(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    inputs: tuple,
    outputs: tuple,
    rtol: float = DEFAULT_RTOL,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """omega (N,), input gains (N, n_in) and output gains (N, n_out) of the exact modes
    (:class:`flexmodes.modal.ModalModel`)."""
    nm = normalised_modes(manipulator, theory=theory, modes=modes, rtol=rtol)
    with one_blas_thread():
        b = channel_gains(manipulator, nm, inputs)
        c = channel_gains(manipulator, nm, outputs)
    return nm.omega, b, c


def static_response(
    manipulator: Manipulator, *, theory: str, inputs: tuple, outputs: tuple, omega: float
) -> np.ndarray:
    """The exact (undamped) response at one frequency ``omega`` (rad/s), (n_out, n_in), in
    displacement terms (acceleration outputs as displacements)."""
    from analytic.frf import frequency_response

    disp = tuple(
        PointMotion(o.point, o.direction) if isinstance(o, PointMotion) else o for o in outputs
    )
    h = frequency_response(
        manipulator, theory=theory, inputs=inputs, outputs=disp, omega=np.array([omega])
    ).H[0]
    return np.real(h)


def displacements_at(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    link: np.ndarray,
    x: np.ndarray,
    rtol: float = DEFAULT_RTOL,
) -> np.ndarray:
    """Global (x, y) displacement of the ``modes`` lowest mass-normalised exact modes at
    sensor points: point k on link ``link[k]`` (1-based) at abscissa ``x[k]`` (m).

    Returns
    -------
    ndarray, shape (modes, s, 2)
    """
    link = np.asarray(link, dtype=int)
    x = np.asarray(x, dtype=float)
    nm = normalised_modes(manipulator, theory=theory, modes=modes, rtol=rtol)
    phi = manipulator.absolute_angles
    out = np.zeros((nm.omega.size, x.size, 2))
    with one_blas_thread():
        for i in np.unique(link):
            sel = np.flatnonzero(link == i)
            xs = np.zeros((nm.table.n, sel.size))
            xs[i - 1] = x[sel]
            f = fields_at(nm, xs)[:, i - 1]  # (m, p, 6)
            c, s = np.cos(phi[i - 1]), np.sin(phi[i - 1])
            out[:, sel, 0] = f[..., U] * c - f[..., V] * s
            out[:, sel, 1] = f[..., U] * s + f[..., V] * c
    return out
