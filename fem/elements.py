"""Local element matrices of the planar frame element, built for many elements at once.

One element of length h carries ten local degrees of freedom, in this order::

    0 u_a    axial displacement at the first node              (m)
    1 v_a    transverse displacement at the first node         (m)
    2 psi_a  rotation of the cross-section at the first node   (rad)
    3 u_b    axial displacement at the second node             (m)
    4 v_b    transverse displacement at the second node        (m)
    5 psi_b  rotation of the cross-section at the second node  (rad)
    6 a      axial bubble, U = 4 xi (1 - xi)                   (m)
    7 c1     transverse bubble, V = 4 xi (1 - xi)              (m)
    8 c2     transverse bubble, V = 8 xi (1 - xi)(1 - 2 xi)    (m)
    9 c3     rotation bubble, Psi = 4 xi (1 - xi)              (rad)

with xi = x / h. A bubble vanishes at both nodes, so it is internal to its element.

Axial field: U(xi) = (1 - xi) u_a + xi u_b + 4 xi (1 - xi) a (docs/FORMULATION.md (E.1)). The
quadratic field makes the
axial frequencies converge as h^4, like the bending ones; the plain linear bar
(``axial="linear"``, bubble dropped) converges as h^2 only and, wherever axial and bending motion
couple (any joint angle other than 0 or 180 degrees), drags every coupled mode down to h^2.

Bending, Euler-Bernoulli: the cubic Hermite element (Psi = V'), consistent mass rho S V^2, no
rotary inertia; its frequencies converge as h^4. The bending bubbles are not used.

Bending, Timoshenko: the interdependent interpolation element (Friedman and Kosmatka 1993, "An
improved two-node Timoshenko beam finite element", Computers & Structures 47(3), 473-481): V cubic
and Psi quadratic, the exact static solution for the four end values, with the shear parameter
phi = 12 E I / (k G S h^2); it is free of shear locking. On its own its shear strain V' - Psi is
constant in the element, while in a vibration mode the shear force varies along the beam, so its
frequencies converge only as h^2 where shear energy matters. The three bubbles complete the
element to V in P3 and Psi in P2 (a space in which V' = Psi is representable, so still no
locking), and the frequencies converge as h^4. Because the nodal functions solve the static
equations, the bubbles are K-orthogonal to them (integrate by parts): the stiffness keeps the
exact static element's nodal block unchanged, and only the mass couples bubbles and nodes.
Consistent mass rho S V^2 + rho I Psi^2.

Stiffness and mass are integrated from the shape functions with a 4-point Gauss rule, exact for
them (integrands of degree <= 6).

Deformation coordinates. An element's strain energy vanishes for its rigid motions (u = u0,
v = v0 + beta x, psi = beta). With the chord rotation beta = (v_b - v_a) / h the seven numbers
(u_b - u_a, psi_a - beta, psi_b - beta, a, c1, c2, c3) (:data:`DEFORMATION_DOFS`) determine the
energy, which is ``delta^T k_def delta`` with ``k_def`` the stiffness restricted to the local DOFs
(u_b, psi_a, psi_b, a, c1, c2, c3). Computed this way, the energy of a smooth, nearly rigid
element motion loses no digits to the cancellation that an assembled ``q^T K q`` suffers (its
round-off grows as (L/h)^4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmodes.model import Link

#: Local DOF positions of the axial field (u_a, u_b, a) and of the bending field
#: (v_a, psi_a, v_b, psi_b, c1, c2, c3) inside the 10-vector of an element.
AXIAL_DOFS = (0, 3, 6)
BENDING_DOFS = (1, 2, 4, 5, 7, 8, 9)
N_LOCAL = 10
#: Local DOFs on which the energy in deformation coordinates is the stiffness (see above).
DEFORMATION_DOFS = (3, 2, 5, 6, 7, 8, 9)

AXIAL_FIELDS: tuple[str, ...] = ("quadratic", "linear")

# 4-point Gauss-Legendre on [0, 1]: exact for polynomials of degree <= 7.
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
GAUSS_XI = 0.5 * (_GAUSS_X + 1.0)
GAUSS_W = 0.5 * _GAUSS_W


def deformation(local: np.ndarray, h: float) -> np.ndarray:
    """Deformation coordinates of local element DOF vectors, docs/FORMULATION.md (E.5).

    Parameters
    ----------
    local : ndarray, shape (E, 10, m)
        Local DOFs of E elements in m states.
    h : float
        Element length, m.

    Returns
    -------
    ndarray, shape (E, 7, m)
        (u_b - u_a, psi_a - beta, psi_b - beta, a, c1, c2, c3), beta = (v_b - v_a) / h.
    """
    beta = (local[:, 4] - local[:, 1]) / h
    return np.stack(
        [
            local[:, 3] - local[:, 0],
            local[:, 2] - beta,
            local[:, 5] - beta,
            local[:, 6],
            local[:, 7],
            local[:, 8],
            local[:, 9],
        ],
        axis=1,
    )


def bending_shapes(
    xi: np.ndarray, h: np.ndarray, phi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Shape functions of V and Psi, and their x-derivatives, on the seven bending DOFs:
    docs/FORMULATION.md (E.2, E.3).

    The DOFs are (v_a, psi_a, v_b, psi_b, c1, c2, c3): the four nodal values with the
    interdependent (exact static) functions, then the bubbles (V = 4 xi (1 - xi), Psi = 0),
    (V = 8 xi (1 - xi)(1 - 2 xi), Psi = 0) and (V = 0, Psi = 4 xi (1 - xi)).

    Parameters
    ----------
    xi : array_like
        Local coordinate x / h in [0, 1]; broadcast against ``h`` and ``phi``.
    h : array_like
        Element length, m.
    phi : array_like
        Shear parameter 12 E I / (k G S h^2); 0 for Euler-Bernoulli.

    Returns
    -------
    nv, dnv, npsi, dnpsi : ndarray, shape (..., 7)
        V = nv . q, dV/dx = dnv . q, Psi = npsi . q, dPsi/dx = dnpsi . q.
    """
    xi, h, phi = np.broadcast_arrays(
        np.asarray(xi, float), np.asarray(h, float), np.asarray(phi, float)
    )
    d = 1.0 / (1.0 + phi)
    x2, x3 = xi * xi, xi * xi * xi
    zero = np.zeros_like(xi)
    b = 4.0 * xi * (1.0 - xi)
    db = 4.0 * (1.0 - 2.0 * xi) / h
    c = 8.0 * (xi - 3.0 * x2 + 2.0 * x3)
    dc = 8.0 * (1.0 - 6.0 * xi + 6.0 * x2) / h
    nv = np.stack(
        [
            d * (2 * x3 - 3 * x2 - phi * xi + 1 + phi),
            d * h * (x3 - (2 + phi / 2) * x2 + (1 + phi / 2) * xi),
            -d * (2 * x3 - 3 * x2 - phi * xi),
            d * h * (x3 - (1 - phi / 2) * x2 - (phi / 2) * xi),
            b,
            c,
            zero,
        ],
        axis=-1,
    )
    dnv = np.stack(
        [
            d * (6 * x2 - 6 * xi - phi) / h,
            d * (3 * x2 - (4 + phi) * xi + (1 + phi / 2)),
            -d * (6 * x2 - 6 * xi - phi) / h,
            d * (3 * x2 - (2 - phi) * xi - phi / 2),
            db,
            dc,
            zero,
        ],
        axis=-1,
    )
    npsi = np.stack(
        [
            6 * d * (x2 - xi) / h,
            d * (3 * x2 - (4 + phi) * xi + 1 + phi),
            -6 * d * (x2 - xi) / h,
            d * (3 * x2 - (2 - phi) * xi),
            zero,
            zero,
            b,
        ],
        axis=-1,
    )
    dnpsi = np.stack(
        [
            6 * d * (2 * xi - 1) / h**2,
            d * (6 * xi - (4 + phi)) / h,
            -6 * d * (2 * xi - 1) / h**2,
            d * (6 * xi - (2 - phi)) / h,
            zero,
            zero,
            db,
        ],
        axis=-1,
    )
    return nv, dnv, npsi, dnpsi


def axial_shapes(
    xi: np.ndarray, h: np.ndarray, axial: str = "quadratic"
) -> tuple[np.ndarray, np.ndarray]:
    """Shape functions of U on (u_a, u_b, a) and their x-derivatives, docs/FORMULATION.md (E.1).

    Parameters
    ----------
    xi, h : array_like
        Local coordinate in [0, 1] and element length (m), broadcast together.
    axial : {"quadratic", "linear"}
        With ``"linear"`` the bubble function is zero.

    Returns
    -------
    nu, dnu : ndarray, shape (..., 3)
    """
    xi, h = np.broadcast_arrays(np.asarray(xi, float), np.asarray(h, float))
    bubble = 1.0 if axial == "quadratic" else 0.0
    nu = np.stack([1.0 - xi, xi, bubble * 4.0 * xi * (1.0 - xi)], axis=-1)
    dnu = np.stack([-1.0 / h, 1.0 / h, bubble * 4.0 * (1.0 - 2.0 * xi) / h], axis=-1)
    return nu, dnu


def deformation_transpose(s: np.ndarray, h: float) -> np.ndarray:
    """Local nodal forces of generalised forces ``s`` conjugate to the deformation coordinates.

    The transpose of :func:`deformation`: ``local . deformation_transpose(s) ==
    deformation(local) . s`` for every local vector.

    Parameters
    ----------
    s : ndarray, shape (E, 7, m)
    h : float
        Element length, m.

    Returns
    -------
    ndarray, shape (E, 10, m)
    """
    shear = (s[:, 1] + s[:, 2]) / h
    return np.stack(
        [-s[:, 0], shear, s[:, 1], s[:, 0], -shear, s[:, 2], s[:, 3], s[:, 4], s[:, 5], s[:, 6]],
        axis=1,
    )


@dataclass(frozen=True, eq=False)
class ElementMatrices:
    """Local 10 x 10 element matrices of ``E`` elements.

    Rows and columns of DOFs an element does not use (the bending bubbles outside the Timoshenko
    theory, the axial bubble of the linear bar) are zero.

    Attributes
    ----------
    axial_stiffness : ndarray, shape (E, 10, 10)
        E S int U'^2 dx.
    bending_stiffness : ndarray, shape (E, 10, 10)
        int E I Psi'^2 + k G S (V' - Psi)^2 dx (Euler-Bernoulli: E I V''^2).
    mass : ndarray, shape (E, 10, 10)
        int rho S (U^2 + V^2) + rho I Psi^2 dx (rho I for the Timoshenko theory only).
    used : ndarray of bool, shape (10,)
        Which local DOFs the element has.
    """

    axial_stiffness: np.ndarray
    bending_stiffness: np.ndarray
    mass: np.ndarray
    used: np.ndarray

    @property
    def stiffness(self) -> np.ndarray:
        """Axial plus bending stiffness, shape (E, 10, 10)."""
        return self.axial_stiffness + self.bending_stiffness


def shear_parameter(link: Link, h: np.ndarray, theory: str) -> np.ndarray:
    """phi = 12 E I / (k G S h^2) for the Timoshenko theory, 0 otherwise (h in m)."""
    h = np.asarray(h, float)
    if theory != "timoshenko":
        return np.zeros_like(h)
    return 12.0 * link.EI / (link.kGS * h * h)


def used_dofs(theory: str, axial: str = "quadratic") -> np.ndarray:
    """Which of the ten local DOFs an element of ``theory`` and ``axial`` field has."""
    used = np.ones(N_LOCAL, dtype=bool)
    if axial == "linear" or theory == "inextensible":
        used[6] = False
    if theory != "timoshenko":
        used[[7, 8, 9]] = False
    return used


def element_matrices(
    link: Link, h: np.ndarray, *, theory: str, axial: str = "quadratic"
) -> ElementMatrices:
    """Local element matrices of elements of lengths ``h`` cut from ``link``: the energies
    docs/FORMULATION.md (E.4) of the shape functions (E.1)-(E.3) and the resultants (F.1).

    Parameters
    ----------
    link : Link
        Section and material (uniform along the link).
    h : array_like, shape (E,)
        Element lengths, m.
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
        ``"timoshenko"``: shear flexibility, rotary inertia and the bending bubbles; the other
        two: the cubic Hermite element (the inextensible constraint is applied in assembly).
    axial : {"quadratic", "linear"}
        Axial field (see the module docstring).

    Returns
    -------
    ElementMatrices

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from fem import element_matrices
    >>> em = element_matrices(link, np.array([0.25]), theory="euler-bernoulli")
    >>> em.mass.shape, np.flatnonzero(em.used)  # no bending bubbles without shear
    ((1, 10, 10), array([0, 1, 2, 3, 4, 5, 6]))
    """
    h = np.atleast_1d(np.asarray(h, float))
    phi = shear_parameter(link, h, theory)
    # Quadrature points broadcast as (E, q); shape-function arrays become (E, q, k).
    hq = h[:, None]
    nv, dnv, npsi, dnpsi = bending_shapes(GAUSS_XI[None, :], hq, phi[:, None])
    nu, dnu = axial_shapes(GAUSS_XI[None, :], hq, axial)
    wq = GAUSS_W[None, :] * hq  # dx = h dxi

    def gram(f: np.ndarray, g: np.ndarray, weight: np.ndarray) -> np.ndarray:
        return np.einsum("eq,eqa,eqb->eab", weight, f, g)

    e = len(h)
    k_ax = np.zeros((e, N_LOCAL, N_LOCAL))
    k_b = np.zeros((e, N_LOCAL, N_LOCAL))
    mass = np.zeros((e, N_LOCAL, N_LOCAL))
    ia = np.ix_(range(e), AXIAL_DOFS, AXIAL_DOFS)
    ib = np.ix_(range(e), BENDING_DOFS, BENDING_DOFS)

    k_ax[ia] = link.ES * gram(dnu, dnu, wq)
    mass[ia] = link.rhoS * gram(nu, nu, wq)
    kb = link.EI * gram(dnpsi, dnpsi, wq)
    mb = link.rhoS * gram(nv, nv, wq)
    if theory == "timoshenko":
        gamma = dnv - npsi  # shear strain V' - Psi
        kb = kb + link.kGS * gram(gamma, gamma, wq)
        mb = mb + link.rhoI * gram(npsi, npsi, wq)
    k_b[ib] = kb
    mass[ib] = mb
    used = used_dofs(theory, axial)
    for a in (k_ax, k_b, mass):
        a[:, ~used, :] = 0.0
        a[:, :, ~used] = 0.0
    return ElementMatrices(axial_stiffness=k_ax, bending_stiffness=k_b, mass=mass, used=used)
