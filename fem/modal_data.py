"""Complete modes and modal models from the beam elements (docs/MODAL_MODELS.md).

The modes of :func:`fem.eigen` are mass-normalised already (phi^T M phi = 1). Everything
else is a linear functional of a DOF vector, built here from the elements' own maps:

- a joint's relative rotation: the first element of link j's rotation at its first node minus
  the last element of link j-1's at its second (the ground's 0 for the shoulder);
- the translation of O_P: the last element of link P-1's (u_b, v_b), turned to global;
- the base-rotation load: the consistent inertia force f_r = sum_e T_e^T m_e r_e of the
  rigid rotation r about O_1, element by element (so that the clamp's own rotation, which is
  no DOF, still couples through the first element's mass), plus the bodies';
- internal forces and strains: recovered by element equilibrium (:mod:`fem.forces`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse.linalg as spla

from fem.assembly import FemModel, assemble
from fem.elements import N_LOCAL, element_matrices
from fem.forces import link_fields
from fem.modal import DEFAULT_ELEMENTS, local_displacements
from fem.spectrum import eigen
from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
)
from flexmodes.modal import ModalData, convention_signs, make_modal_data
from flexmodes.model import Manipulator, stations


def _scatter(model: FemModel, mesh, element: int, local_row: np.ndarray) -> np.ndarray:
    """The global row r with r . q = local_row . (local DOFs of ``element``), shape (N,)."""
    out = np.zeros(model.n_dof)
    g = local_row @ mesh.transform[element]
    dofs = mesh.dofs[element]
    keep = dofs >= 0
    np.add.at(out, dofs[keep], g[keep])
    return out


def joint_rotation_row(model: FemModel, joint: int) -> np.ndarray:
    """Row of the relative rotation of joint ``joint`` (1-based), shape (N,)."""
    first = np.zeros(N_LOCAL)
    first[2] = 1.0
    row = _scatter(model, model.links[joint - 1], 0, first)
    if joint > 1:
        last = np.zeros(N_LOCAL)
        last[5] = 1.0
        prev = model.links[joint - 2]
        row -= _scatter(model, prev, prev.n_elements - 1, last)
    return row


def translation_rows(model: FemModel, point: int) -> np.ndarray:
    """Rows of the global (x, y) translation of O_point (2 .. n + 1), shape (2, N)."""
    mesh = model.links[point - 2]
    phi = float(model.manipulator.absolute_angles[point - 2])
    c, s = math.cos(phi), math.sin(phi)
    rows = np.zeros((2, N_LOCAL))
    rows[0, 3], rows[0, 4] = c, -s  # global x = c u - s v
    rows[1, 3], rows[1, 4] = s, c
    last = mesh.n_elements - 1
    return np.stack([_scatter(model, mesh, last, r) for r in rows])


def rigid_rotation_load(model: FemModel) -> tuple[np.ndarray, float]:
    """The consistent inertia force f_r = M r of the rigid rotation about O_1 (N,) and
    r^T M r (kg m^2), both including the clamped DOFs' coupling (see the module)."""
    man = model.manipulator
    f = np.zeros(model.n_dof)
    total = 0.0
    origins = man.joint_positions[:-1]
    for i, (mesh, link) in enumerate(zip(model.links, man.links, strict=True)):
        phi = float(man.absolute_angles[i])
        c, s = math.cos(phi), math.sin(phi)
        xa = mesh.h * np.arange(mesh.n_elements)
        nodes = np.stack([xa, xa + mesh.h], axis=1)  # (E, 2)
        px = origins[i, 0] + nodes * c
        py = origins[i, 1] + nodes * s
        r = np.zeros((mesh.n_elements, N_LOCAL))
        r[:, [0, 3]] = -c * py + s * px  # local u of (-Y, X)
        r[:, [1, 4]] = s * py + c * px  # local v
        r[:, [2, 5]] = 1.0
        em = element_matrices(link, np.array([mesh.h]), theory=model.theory, axial=model.axial)
        mass = em.mass[0]
        local = r @ mass.T  # (E, 10)
        body = np.zeros((mesh.n_elements, N_LOCAL))
        body[-1, 3:6] = np.array([link.tip_mass, link.tip_mass, link.tip_inertia]) * r[-1, 3:6]
        local = local + body
        total += float(np.einsum("ea,ea->", r, local))
        g = mesh.transpose_action(local[:, :, None])[:, :, 0]  # (E, g)
        keep = mesh.dofs >= 0
        np.add.at(f, mesh.dofs[keep], g[keep])
    return f, total


def _model_and_modes(manipulator: Manipulator, theory: str, modes: int, elements: int):
    model = assemble(manipulator, theory=theory, elements=elements)
    return model, eigen(model, modes=modes)


def modal_data(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    elements: int = DEFAULT_ELEMENTS,
) -> ModalData:
    """Complete mass-normalised modes of the fem model (:class:`flexmodes.modal.ModalData`)."""
    model, sol = _model_and_modes(manipulator, theory, modes, elements)
    st = stations(manipulator)
    fl = link_fields(model, sol.vectors, sol.eigenvalues, st.x)
    rot = np.stack(
        [
            joint_rotation_row(model, j + 1) @ sol.vectors
            if not manipulator.joints[j].is_rigid
            else np.zeros(sol.vectors.shape[1])
            for j in range(manipulator.n_links)
        ],
        axis=1,
    )
    f_r, total = rigid_rotation_load(model)
    return make_modal_data(
        manipulator,
        solver="fem",
        theory=theory,
        omega=np.sqrt(sol.eigenvalues),
        u=fl.u,
        v=fl.v,
        psi=fl.psi,
        axial_force=fl.axial_force,
        shear_force=fl.shear_force,
        bending_moment=fl.bending_moment,
        joint_rotation=rot,
        participation=f_r @ sol.vectors,
        rigid_inertia=total,
        details={
            "elements_per_link": model.elements,
            "n_dof": model.n_dof,
            "internal_forces": "element equilibrium (fem/forces.py)",
        },
    )


def input_vectors(model: FemModel, inputs: tuple) -> np.ndarray:
    """Generalised forces of unit inputs, shape (N, n_in)."""
    cols = []
    for inp in inputs:
        if isinstance(inp, JointTorque):
            cols.append(joint_rotation_row(model, inp.joint))
        elif isinstance(inp, PointForce):
            cols.append(translation_rows(model, inp.point)[0 if inp.direction == "x" else 1])
        elif isinstance(inp, BaseRotation):
            cols.append(-rigid_rotation_load(model)[0])
        else:
            raise ValueError(f"not an input: {inp!r}")
    return np.stack(cols, axis=1)


def output_values(
    model: FemModel,
    vectors: np.ndarray,
    lam: np.ndarray,
    outputs: tuple,
    base: np.ndarray | None = None,
) -> np.ndarray:
    """Each output of each state (in displacement terms), shape (m, n_out); ``base`` the
    base angular acceleration each state responds to (:func:`fem.forces.link_fields`)."""
    vectors = np.asarray(vectors, float)
    out = np.zeros((vectors.shape[1], len(outputs)))
    man = model.manipulator
    for k, o in enumerate(outputs):
        if isinstance(o, JointAngle):
            out[:, k] = joint_rotation_row(model, o.joint) @ vectors
        elif isinstance(o, PointMotion):
            out[:, k] = translation_rows(model, o.point)[0 if o.direction == "x" else 1] @ vectors
        elif isinstance(o, Strain):
            x = np.zeros((man.n_links, 1))
            x[o.link - 1, 0] = o.x
            fl = link_fields(model, vectors, lam, x, base)
            i = o.link - 1
            link = man.links[i]
            axial = 0.0 if model.theory == "inextensible" else fl.axial_force[:, i, 0] / link.ES
            out[:, k] = axial - o.fibre_of(man) * fl.bending_moment[:, i, 0] / link.EI
        else:
            raise ValueError(f"not an output: {o!r}")
    return out


def modal_gains(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    inputs: tuple,
    outputs: tuple,
    elements: int = DEFAULT_ELEMENTS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """omega (N,), input gains (N, n_in), output gains (N, n_out) of the fem modes."""
    model, sol = _model_and_modes(manipulator, theory, modes, elements)
    u, v = local_displacements(model, sol.vectors, stations(manipulator).x)
    q = sol.vectors * convention_signs(manipulator, u, v)[None, :]
    b = q.T @ input_vectors(model, inputs)
    c = output_values(model, q, sol.eigenvalues, outputs)
    return np.sqrt(sol.eigenvalues), b, c


def static_response(
    manipulator: Manipulator,
    *,
    theory: str,
    inputs: tuple,
    outputs: tuple,
    omega: float,
    elements: int = DEFAULT_ELEMENTS,
) -> np.ndarray:
    """The fem model's response at one frequency, (K - omega^2 M)^{-1} f, as outputs
    (n_out, n_in) in displacement terms."""
    model = assemble(manipulator, theory=theory, elements=elements)
    lam = float(omega) ** 2
    lu = spla.splu((model.stiffness - lam * model.mass).tocsc())
    x = lu.solve(input_vectors(model, inputs))
    base = np.array([isinstance(i, BaseRotation) for i in inputs], dtype=float)
    return output_values(model, x, np.full(x.shape[1], lam), outputs, base).T
