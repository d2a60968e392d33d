"""Internal forces of the beam elements, recovered by element equilibrium.

Differentiating the element fields (N = E S U', M = E I Psi', docs/FORMULATION.md (F.1)) loses
an order of accuracy and
leaves the shear of the cubic Hermite element constant; instead the stress resultants are
taken from each element's dynamic equilibrium. For a harmonic state q at omega^2 = lambda,
the element's end forces f = (k - lambda m) q_e are (-N, -T, -M) at its first node
(:mod:`fem.elements`, the sign convention of the exact member too); inside the element the
field equations N' = -lambda rho S U, T' = -lambda rho S V, M' = -T - lambda rho I Psi

    N(x) = N(a) - lambda rho S int_a^x U
    T(x) = T(a) - lambda rho S int_a^x V
    M(x) = M(a) - T(a) (x - a) + lambda rho S int_a^x (x - t) V(t) dt - lambda rho I int_a^x Psi

(docs/FORMULATION.md (E.9), integrating docs/FORMULATION.md (F.2, F.3, F.4))

(M' + T + lambda rho I Psi = 0), with the element's own interpolated U, V, Psi, integrated
exactly by a 4-point Gauss rule on [a, x] (integrands of degree <= 4). The elastic part of
f comes from the deformation coordinates (k_def, :func:`fem.elements.deformation`), which
keeps a nearly rigid element's small forces free of cancellation.

The inextensible theory's axial force is a constraint reaction that the elements do not
carry: it is returned as NaN.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fem.assembly import FemModel
from fem.elements import (
    AXIAL_DOFS,
    BENDING_DOFS,
    GAUSS_W,
    GAUSS_XI,
    axial_shapes,
    bending_shapes,
    deformation,
    deformation_transpose,
    element_matrices,
)


class LinkFields(NamedTuple):
    """Fields of state vectors at abscissae of the links, each (m, n, P)."""

    u: np.ndarray
    v: np.ndarray
    psi: np.ndarray
    axial_force: np.ndarray
    shear_force: np.ndarray
    bending_moment: np.ndarray


def _locate(mesh, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(x, float) / mesh.h
    e = np.clip(np.floor(s).astype(int), 0, mesh.n_elements - 1)
    return e, s - e


def link_fields(
    model: FemModel,
    vectors: np.ndarray,
    lam: np.ndarray,
    x: np.ndarray,
    base: np.ndarray | None = None,
) -> LinkFields:
    """U, V, Psi and the recovered N, T, M of states ``vectors`` at abscissae ``x``.

    Parameters
    ----------
    model : FemModel
    vectors : ndarray, shape (N, m)
        Global DOF vectors (modes, or a forced harmonic response).
    lam : ndarray, shape (m,)
        omega^2 of each, rad^2/s^2 (the eigenvalue of a mode).
    x : ndarray, shape (n, P)
        Abscissae on each link, m.
    base : ndarray, shape (m,), optional
        The base angular acceleration alpha (rad/s^2) each state is the relative response
        to: its rigid rotation's inertia, -rho S alpha (U_r, V_r) and -rho I alpha, loads every
        element (the inertia force density is rho S (lambda U - alpha U_r), ...).

    Returns
    -------
    LinkFields
        Each (m, n, P); N NaN for the inextensible theory.
    """
    vectors = np.asarray(vectors, float)
    lam = np.asarray(lam, float)
    x = np.asarray(x, float)
    m = vectors.shape[1]
    alpha = np.zeros(m) if base is None else np.asarray(base, float)
    shape = (m, *x.shape)
    out = [np.empty(shape) for _ in range(6)]
    man = model.manipulator
    for i, (mesh, link) in enumerate(zip(model.links, man.links, strict=True)):
        e, xi = _locate(mesh, x[i])
        local = mesh.local_dofs(vectors, elements=e)  # (P, 10, m)
        em = element_matrices(link, np.array([mesh.h]), theory=model.theory, axial=model.axial)
        d = deformation(local, mesh.h)
        elastic = deformation_transpose(mesh.k_def @ d, mesh.h)
        # the rigid rotation about O_1 in the link frame: U_r constant, V_r linear, Psi_r = 1
        phi = float(man.absolute_angles[i])
        c, s = np.cos(phi), np.sin(phi)
        ox, oy = man.joint_positions[i]
        u_r = -c * oy + s * ox
        v_r0 = s * oy + c * ox  # V_r = n . (-Y, X) = v_r0 + x with (X, Y) = O_i + x e_i

        xa = e * mesh.h
        r_loc = np.zeros((e.size, 10))
        r_loc[:, [0, 3]] = u_r
        r_loc[:, 1], r_loc[:, 4] = v_r0 + xa, v_r0 + xa + mesh.h
        r_loc[:, [2, 5]] = 1.0
        inertial = np.einsum("ab,pbm->pam", em.mass[0], local) * lam[None, None, :]
        inertial -= np.einsum("ab,pb->pa", em.mass[0], r_loc)[:, :, None] * alpha[None, None, :]
        f = elastic - inertial
        n_a, t_a, m_a = -f[:, 0], -f[:, 1], -f[:, 2]  # (P, m)
        # fields at the stations and at Gauss points on [a, x]
        nu, _ = axial_shapes(xi, mesh.h, model.axial)
        nv, _, npsi, _ = bending_shapes(xi, mesh.h, mesh.phi)
        la, lb = local[:, list(AXIAL_DOFS)], local[:, list(BENDING_DOFS)]
        out[0][:, i] = np.einsum("pk,pkm->mp", nu, la)
        out[1][:, i] = np.einsum("pk,pkm->mp", nv, lb)
        out[2][:, i] = np.einsum("pk,pkm->mp", npsi, lb)
        tg = xi[:, None] * GAUSS_XI[None, :]  # (P, 4)
        wg = (xi * mesh.h)[:, None] * GAUSS_W[None, :]
        nug, _ = axial_shapes(tg, mesh.h, model.axial)
        nvg, _, npsig, _ = bending_shapes(tg, mesh.h, mesh.phi)
        ug = np.einsum("pgk,pkm->pgm", nug, la)
        vg = np.einsum("pgk,pkm->pgm", nvg, lb)
        psig = np.einsum("pgk,pkm->pgm", npsig, lb)
        arm = ((xi[:, None] - tg) * mesh.h)[:, :, None]  # x - t
        lever = (xi * mesh.h)[:, None]
        # accelerations' integrals: lambda times the field less alpha times the rigid rotation's
        vrg = (v_r0 + xa[:, None] + tg * mesh.h)[:, :, None]  # (P, 4, 1)
        int_u = lam * np.einsum("pg,pgm->pm", wg, ug) - alpha * (u_r * wg.sum(1))[:, None]
        int_v = lam * np.einsum("pg,pgm->pm", wg, vg) - alpha * np.einsum("pg,pgk->pk", wg, vrg)
        int_xv = lam * np.einsum("pg,pgm->pm", wg, arm * vg) - alpha * np.einsum(
            "pg,pgk->pk", wg, arm * vrg
        )
        int_psi = lam * np.einsum("pg,pgm->pm", wg, psig) - alpha * wg.sum(1)[:, None]
        rho_s = link.rhoS
        rho_i = link.rhoI if model.theory == "timoshenko" else 0.0
        n_x = n_a - rho_s * int_u
        t_x = t_a - rho_s * int_v
        m_x = m_a - t_a * lever + rho_s * int_xv - rho_i * int_psi
        out[3][:, i] = np.nan if model.theory == "inextensible" else n_x.T
        out[4][:, i] = t_x.T
        out[5][:, i] = m_x.T
    return LinkFields(*out)
