"""The degrees of freedom of a chain and their assembly operators, vectorised over postures.

The DOFs are the *deformation coordinates* of :mod:`analytic.dynamic_stiffness.dofs` (psi1(0) for an
elastic shoulder; per link its extension e_i, unless inextensible, its deflection b_i and
bending rotation r_i; dpsi_{i+1} for an elastic joint after it). Their numbering
(:class:`Layout`) depends only on which joints are elastic and on the theory; the operators that
give each member's end displacements from them (:class:`Geometry`) depend on the posture and are
built here for many postures at once, without a Python loop over links or postures: the
rotation of the start of link i is an exclusive cumulative sum of the bending and joint
rotations before it, the translation of its start one of the link vectors before it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analytic.member.constants import exact_cos_sin_deg


@dataclass(frozen=True)
class Layout:
    """The DOF numbering of a chain (independent of the posture).

    Attributes
    ----------
    labels : tuple of str
        ``"psi1(0)"``, ``"e1"``, ``"b1"``, ``"r1"``, ``"dpsi2"``, ... in DOF order.
    ext, defl, rot : ndarray of int, shape (n,)
        DOF of e_i (-1 for an inextensible link), b_i and r_i.
    joint : ndarray of int, shape (n,)
        DOF of the rotation of the elastic joint before link i: joint[0] the shoulder's
        psi1(0), joint[i] dpsi_{i+1} in the 1-based naming; -1 where the joint is rigid.
    springs : ndarray, shape (N,)
        The joint spring acting on each DOF (0 elsewhere), N m/rad.
    """

    labels: tuple[str, ...]
    ext: np.ndarray
    defl: np.ndarray
    rot: np.ndarray
    joint: np.ndarray
    springs: np.ndarray

    @property
    def n_dofs(self) -> int:
        """Number of DOFs N."""
        return len(self.labels)


def layout(n: int, rigid_axial: bool, joint_k: tuple) -> Layout:
    """The :class:`Layout` of an n-link chain.

    Formulation: docs/FORMULATION.md (D.4).

    Parameters
    ----------
    n : int
    rigid_axial : bool
        Inextensible links (no extension DOFs).
    joint_k : tuple of (float or None), length n
        k_T of joint i + 1 (joint_k[0] the shoulder), None for a rigid joint.
    """
    labels: list[str] = []
    springs: list[float] = []
    ext, defl, rot, joint = (np.full(n, -1) for _ in range(4))

    def new(label: str, k: float = 0.0) -> int:
        labels.append(label)
        springs.append(k)
        return len(labels) - 1

    for i in range(n):
        if joint_k[i] is not None:
            joint[i] = new("psi1(0)" if i == 0 else f"dpsi{i + 1}", float(joint_k[i]))
        if not rigid_axial:
            ext[i] = new(f"e{i + 1}")
        defl[i] = new(f"b{i + 1}")
        rot[i] = new(f"r{i + 1}")
    out = Layout(
        labels=tuple(labels), ext=ext, defl=defl, rot=rot, joint=joint, springs=np.array(springs)
    )
    for arr in (out.ext, out.defl, out.rot, out.joint, out.springs):
        arr.setflags(write=False)
    return out


@dataclass(frozen=True)
class Geometry:
    """The posture-dependent assembly operators of P postures of one chain (physical DOFs).

    Attributes
    ----------
    relative : ndarray, shape (P, n, 6, N)
        Each member's deformation coordinates (U0, V0, Psi0, e, b, r) in its frame from the
        DOFs (e zero for an inextensible link).
    gather : ndarray, shape (P, n, 6, N)
        Each member's end displacements (U0, V0, Psi0, UL, VL, PsiL) in its frame.
    translations : ndarray, shape (P, n + 1, 2, N)
        Translation of node O_j in the frame of link 1 (O_1 first).
    bodies : ndarray, shape (P, N, N)
        Mass matrix of the lumped bodies (M_i on both translations of O_{i+1}, J_i on
        Psi_i(L)), kg and kg m^2.
    """

    relative: np.ndarray
    gather: np.ndarray
    translations: np.ndarray
    bodies: np.ndarray


def geometry(
    lay: Layout,
    lengths: np.ndarray,
    tip_mass: np.ndarray,
    tip_inertia: np.ndarray,
    angles_deg: np.ndarray,
) -> Geometry:
    """The :class:`Geometry` of P postures.

    Formulation: docs/FORMULATION.md (D.5).

    Parameters
    ----------
    lay : Layout
    lengths, tip_mass, tip_inertia : ndarray, shape (n,)
        m, kg, kg m^2.
    angles_deg : ndarray, shape (P, n - 1)
        theta_2 ... theta_n of each posture, degrees (theta_1 never enters).
    """
    n = lengths.size
    ndof = lay.n_dofs
    angles = np.asarray(angles_deg, dtype=float)
    p = angles.shape[0]
    eye = np.eye(ndof)
    rows = np.arange(n)
    e_row = np.zeros((n, ndof))
    has_ext = lay.ext >= 0
    e_row[rows[has_ext], lay.ext[has_ext]] = 1.0
    b_row, r_row = eye[lay.defl], eye[lay.rot]
    j_row = np.zeros((n, ndof))
    elastic = lay.joint >= 0
    j_row[rows[elastic], lay.joint[elastic]] = 1.0
    # Psi_i(0) = psi1(0) + sum_{k < i} (r_k + dpsi_{k+1}): the joint rotation before link i
    # is included, an exclusive sum of the bending rotations before it
    psi0 = np.cumsum(j_row, axis=0)
    psi0[1:] += np.cumsum(r_row[:-1], axis=0)
    # each angle reduced modulo a turn before the sum (np.fmod is exact): a sum of raw
    # degrees loses the smaller angles to the rounding of a large one
    turns = np.cumsum(np.fmod(angles, 360.0), axis=1)
    cum = np.concatenate([np.zeros((p, 1)), turns], axis=1)  # (P, n)
    c, s = exact_cos_sin_deg(cum)
    axis = np.stack([c, s], axis=-1)  # (P, n, 2)
    normal = np.stack([-s, c], axis=-1)
    lateral = b_row + lengths[:, None] * psi0  # (n, N)
    step = axis[..., None] * e_row[None, :, None, :] + normal[..., None] * lateral[None, :, None, :]
    trans = np.zeros((p, n + 1, 2, ndof))
    np.cumsum(step, axis=1, out=trans[:, 1:])
    start = trans[:, :-1]  # (P, n, 2, N)
    u0 = np.einsum("pna,pnaj->pnj", axis, start)
    v0 = np.einsum("pna,pnaj->pnj", normal, start)
    relative = np.empty((p, n, 6, ndof))
    relative[:, :, 0] = u0
    relative[:, :, 1] = v0
    relative[:, :, 2] = psi0
    relative[:, :, 3] = e_row
    relative[:, :, 4] = b_row
    relative[:, :, 5] = r_row
    gather = relative.copy()
    gather[:, :, 3] += u0
    gather[:, :, 4] = v0 + lateral
    gather[:, :, 5] += psi0
    # lumped bodies: M_i on the translation of O_{i+1}, J_i on the rotation at the end of link i
    tip = trans[:, 1:] * np.sqrt(tip_mass)[None, :, None, None]
    tip = tip.reshape(p, 2 * n, ndof)
    end_rot = (psi0 + r_row) * np.sqrt(tip_inertia)[:, None]
    bodies = np.swapaxes(tip, -1, -2) @ tip + (end_rot.T @ end_rot)[None]
    return Geometry(relative=relative, gather=gather, translations=trans, bodies=bodies)


_GAUSS_T, _GAUSS_W = np.polynomial.legendre.leggauss(4)


def member_pencil(
    L: np.ndarray,
    EI: np.ndarray,
    ES: np.ndarray,
    kGS: np.ndarray,
    rhoS: np.ndarray,
    rhoI: np.ndarray,
    rigid_axial: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Static stiffness K(0) and mass -dK/d(omega^2) at 0 of exact members, on their
    deformation coordinates (U0, V0, Psi0, e, b, r), shape (n, 6, 6) each.

    Formulation: docs/FORMULATION.md (R.1, R.2).

    Both are energies of the member's static shape functions (the exact solutions of the
    field equations at omega = 0): with the start clamped, a tip deflection b and rotation r
    are carried by a constant shear force and a linear moment, so Psi = a x + c x^2 and
    V = g x + a x^2 / 2 + c x^3 / 3 with the constant shear strain g = -2 sigma L^2 c,
    sigma = E I / (k G S L^2) (0 for Euler-Bernoulli); U = U0 + e x / L (U = U0 for an
    inextensible link). Then K(0) = int E S U'^2 + E I Psi'^2 + k G S g^2 and, by the identity
    -dK/d(omega^2) = int rho S (U^2 + V^2) + rho I Psi^2 over the exact shapes (Richards and
    Leung, J. Sound Vib. 55 (1977) 363), the consistent mass of those shapes, both integrated
    exactly by a 4-point Gauss rule (the integrands are polynomials of degree <= 6).
    """
    n = L.size
    sigma = np.where(np.isfinite(kGS), EI / (kGS * L**2), 0.0)
    # [a, c] from [r, b]: r = a L + c L^2, b = a L^2 / 2 + c L^3 (1/3 - 2 sigma)
    det = -(L**4) * (1.0 / 6.0 + 2.0 * sigma)
    a_r, c_r = L**3 * (1.0 / 3.0 - 2.0 * sigma) / det, -0.5 * L**2 / det
    a_b, c_b = -(L**2) / det, L / det
    x = 0.5 * L[:, None] * (_GAUSS_T[None, :] + 1.0)  # (n, 4)
    wx = 0.5 * L[:, None] * _GAUSS_W[None, :]
    # shape values per coordinate (U0, V0, Psi0, e, b, r): (n, 4, 6)
    u = np.zeros((n, 4, 6))
    v = np.zeros((n, 4, 6))
    psi = np.zeros((n, 4, 6))
    u[:, :, 0] = 1.0
    if not rigid_axial:
        u[:, :, 3] = x / L[:, None]
    v[:, :, 1] = 1.0
    v[:, :, 2] = x
    psi[:, :, 2] = 1.0
    for col, a, c in ((4, a_b, c_b), (5, a_r, c_r)):
        a, c = a[:, None], c[:, None]
        g = -2.0 * (sigma * L**2)[:, None] * c
        psi[:, :, col] = a * x + c * x**2
        v[:, :, col] = g * x + 0.5 * a * x**2 + c * x**3 / 3.0
    wm = wx * rhoS[:, None]
    mass = np.swapaxes(u * wm[:, :, None], -1, -2) @ u
    mass += np.swapaxes(v * wm[:, :, None], -1, -2) @ v
    mass += np.swapaxes(psi * (wx * rhoI[:, None])[:, :, None], -1, -2) @ psi
    # strains: U' = e / L, Psi' = a + 2 c x, and the constant shear strain g = -2 sigma L^2 c,
    # whose energy k G S g^2 L = 4 E I sigma L^3 c^2 is finite (and 0) for Euler-Bernoulli
    curv = np.zeros((n, 4, 6))
    cc = np.zeros((n, 6))
    for col, a, c in ((4, a_b, c_b), (5, a_r, c_r)):
        curv[:, :, col] = a[:, None] + 2.0 * c[:, None] * x
        cc[:, col] = c
    stiff = np.swapaxes(curv * (wx * EI[:, None])[:, :, None], -1, -2) @ curv
    stiff += (4.0 * EI * sigma * L**3)[:, None, None] * cc[:, :, None] * cc[:, None, :]
    if not rigid_axial:
        stiff[:, 3, 3] += ES / L
    return 0.5 * (stiff + np.swapaxes(stiff, -1, -2)), 0.5 * (mass + np.swapaxes(mass, -1, -2))


def assemble(
    local: np.ndarray,
    gather: np.ndarray,
    *,
    springs: np.ndarray,
    bodies: np.ndarray | None = None,
    omega: np.ndarray | None = None,
    gather_t: np.ndarray | None = None,
) -> np.ndarray:
    """The assembled matrix sum_i G_i^T K_i G_i + S - omega^2 B, symmetrised.

    Formulation: docs/FORMULATION.md (D.7).

    The one assembly of the method: the dynamic stiffness (members' ``local_rel`` on the
    deformation coordinates, or their stiffness on the end displacements for complex, damped
    members), and the static stiffness and mass of the Ritz pencil (``omega`` None).

    Parameters
    ----------
    local : ndarray, shape (m, n, 6, 6) (or (1, n, 6, 6), broadcast)
        Member matrices K_i, real or complex.
    gather : ndarray, shape (n, 6, N) or (m, n, 6, N)
        G_i: the members' end vectors from the DOFs.
    springs : ndarray, shape (N, N) or (m, N, N)
        Added as it is (the joint springs, or the bodies for a mass matrix).
    bodies : ndarray, shape (N, N) or (m, N, N), optional
        Subtracted times omega^2.
    omega : ndarray, shape (m,), optional
        Circular frequencies, rad/s (with ``bodies``).
    gather_t : ndarray, shape (N, 6 n) or (m, N, 6 n), optional
        The stacked G^T, if at hand as a contiguous array (faster when one structure is
        assembled many times); by default a view of ``gather``.

    Returns
    -------
    ndarray, shape (m, N, N)
    """
    n, ndof = gather.shape[-3], gather.shape[-1]
    tmp = local @ gather
    m = tmp.shape[0]
    if gather_t is None:
        gather_t = np.swapaxes(gather.reshape((*gather.shape[:-3], 6 * n, ndof)), -1, -2)
    k = gather_t @ tmp.reshape(m, 6 * n, ndof)
    k += springs
    if bodies is not None:
        if omega is None:
            raise ValueError("assemble: bodies need the frequencies omega")
        k -= (omega**2)[:, None, None] * bodies
    return 0.5 * (k + np.swapaxes(k, -1, -2))


def static_reference_omega(L: np.ndarray, EI: np.ndarray, rhoS: np.ndarray) -> float:
    """The smallest first clamped-free bending frequency of the links, rad/s (Euler-Bernoulli
    estimate (1.875 / L)^2 sqrt(E I / (rho S)))."""
    return float(np.min((1.875 / L) ** 2 * np.sqrt(EI / rhoS)))


__all__ = ["Geometry", "Layout", "assemble", "geometry", "layout", "member_pencil"]
