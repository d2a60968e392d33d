"""Assembly of the sparse stiffness and mass matrices of a manipulator.

Every element's ten local DOFs (see :mod:`fem.elements`) are a linear map of a few global
DOFs: ``local = transform @ q[dofs]``. For the theories with axial dynamics the global DOFs of a
node are (u, v, psi) in the global frame and ``transform`` is the rotation of the link; for the
inextensible theory they are the local transverse displacement and the rotation of each node,
and ``transform`` also carries the exact constraint that makes the axial displacement of a link
one rigid translation. The element matrices in global DOFs are ``transform^T k transform``, all
elements of a link at once; their COO triplets are summed into CSR matrices.

Global DOFs are numbered node by node along the chain (the bubbles of an element between its
nodes), so that K and M stay banded.

Joints: a rigid joint is one node shared by the two links. An elastic joint is one point with
shared translations and two rotations, psi_before on the side of link i-1 and psi_after on the
side of link i, joined by the spring k_T. The shoulder is clamped (u = v = psi = 0) or a spring
k_T to the ground (u = v = 0). The body M_i, J_i sits on the last node of link i, on the rotation
of link i's side.

A joint spring of nonzero stiffness acts on one DOF alone: the shoulder's on psi itself, an
elastic joint's on the relative rotation delta = psi_after - psi_before, which is the joint's
second rotational DOF (master-slave: the first element of link i reads psi_after = psi_before +
delta). Its energy is k_T delta^2 / 2, a diagonal entry. With the two absolute rotations as DOFs
instead, K would carry the block k_T [[1, -1], [-1, 1]], with k_T h / (E I) up to ~1e10 in the
joint sweeps, and every product, factorisation and energy that forms psi_after - psi_before
would lose about log10(k_T h / (E I)) digits (a stiff joint's twist is ~1e-10 of its
rotations). A pin (k_T = 0) keeps the absolute psi_after as its DOF: it has no spring to isolate.

Inextensible links (master-slave elimination, no penalty): with t(O_i) the translation of the
joint O_i, every point of link i has the axial displacement U_i = e_i . t(O_i), and the distal
node has t(O_{i+1}) = U_i e_i + w n_i, with w its own transverse DOF. Hence U_1 = 0 (the shoulder
does not translate) and U_i = cos(theta_i) U_{i-1} + sin(theta_i) w(O_i): each U_i is a fixed
combination of the transverse DOFs of the joints before it, for any posture, including a straight
one (theta_i = 0 gives U_i = U_{i-1}). The transverse displacement of link i at O_i is
-sin(theta_i) U_{i-1} + cos(theta_i) w(O_i). The axial strain energy is identically zero on this
subspace and is left out; the consistent axial mass summed over the link gives rho S L_i U_i^2 / 2,
the rigid axial translation's kinetic energy.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fem.elements import (
    AXIAL_FIELDS,
    DEFORMATION_DOFS,
    N_LOCAL,
    deformation,
    deformation_transpose,
    element_matrices,
    shear_parameter,
    used_dofs,
)
from flexmodes.model import Joint, Manipulator, check_theory


@dataclass(frozen=True, eq=False)
class LinkMesh:
    """The mesh of one link and the map from global DOFs to its elements' local DOFs.

    Attributes
    ----------
    length : float
        L_i, m.
    n_elements : int
        Elements on the link, E.
    h : float
        Element length L_i / E, m.
    phi : float
        Shear parameter of its elements (0 unless Timoshenko).
    dofs : ndarray of int, shape (E, g)
        Global DOFs each element depends on; -1 marks a slot that is not a DOF (fixed or unused).
    transform : ndarray, shape (E, 10, g)
        Local DOFs of element e (see :mod:`fem.elements`) = ``transform[e] @ q[dofs[e]]``.
    k_def : ndarray, shape (7, 7)
        Element stiffness in deformation coordinates (:func:`fem.elements.deformation`); the
        same for every element of the link.
    k_def_axial : ndarray, shape (7, 7)
        Its axial part (zero for the inextensible theory).
    """

    length: float
    n_elements: int
    h: float
    phi: float
    dofs: np.ndarray
    transform: np.ndarray
    k_def: np.ndarray | None = None
    k_def_axial: np.ndarray | None = None

    @functools.cached_property
    def runs(self) -> np.ndarray:
        """First element of each run of consecutive elements with the same ``transform``.

        A link's elements share one transform but for the first (a joint spring's extra
        rotation, or the inextensible link's joint motion), so there are one to three runs;
        products with the transform are then a few dense products instead of E small ones.
        """
        return transform_runs(self.transform)

    def local_dofs(self, vectors: np.ndarray, elements: np.ndarray | None = None) -> np.ndarray:
        """Local element DOFs of global DOF vectors.

        Parameters
        ----------
        vectors : ndarray, shape (N, m)
            Global DOF vectors (m of them).
        elements : ndarray of int, shape (P,), optional
            Only these elements (default: all, in order).

        Returns
        -------
        ndarray, shape (E, 10, m), or (P, 10, m) with ``elements``
        """
        vectors = np.asarray(vectors, float)
        if elements is not None:
            dofs = self.dofs[elements]
            gathered = _gather(vectors, dofs)
            return np.einsum("pag,pgm->pam", self.transform[elements], gathered)
        gathered = _gather(vectors, self.dofs)
        out = np.empty((self.n_elements, self.transform.shape[1], vectors.shape[1]))
        for start, stop in _run_bounds(self.runs, self.n_elements):
            out[start:stop] = self.transform[start] @ gathered[start:stop]
        return out

    def transpose_action(self, forces: np.ndarray) -> np.ndarray:
        """``transform[e]^T @ forces[e]`` of every element: local forces to its global DOFs.

        Parameters
        ----------
        forces : ndarray, shape (E, 10, m)

        Returns
        -------
        ndarray, shape (E, g, m)
        """
        out = np.empty((self.n_elements, self.transform.shape[2], forces.shape[2]))
        for start, stop in _run_bounds(self.runs, self.n_elements):
            out[start:stop] = self.transform[start].T @ forces[start:stop]
        return out


def _gather(vectors: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """``vectors[dofs]``, shape (*dofs.shape, m), with zeros where a slot is -1 (not a DOF)."""
    valid = dofs >= 0
    out = vectors[np.where(valid, dofs, 0)]
    out[~valid] = 0.0
    return out


def transform_runs(transform: np.ndarray) -> np.ndarray:
    """Indices where a run of equal consecutive matrices of ``transform`` (E, d, g) starts."""
    if len(transform) <= 1:
        return np.zeros(1, dtype=int)
    change = np.any(transform[1:] != transform[:-1], axis=(1, 2))
    return np.concatenate([[0], np.flatnonzero(change) + 1])


def _run_bounds(runs: np.ndarray, n: int) -> list[tuple[int, int]]:
    stops = [*runs[1:].tolist(), n]
    return list(zip(runs.tolist(), stops, strict=True))


@dataclass(frozen=True, eq=False)
class FemModel:
    """The assembled finite-element model of a manipulator.

    Attributes
    ----------
    manipulator : Manipulator
    theory : str
    elements : int
        Elements per link.
    axial : str
        Axial field of the elements, ``"quadratic"`` or ``"linear"``.
    stiffness : scipy.sparse.csr_matrix, shape (N, N)
        K (N/m, N, N m entries), symmetric positive semi-definite.
    mass : scipy.sparse.csr_matrix, shape (N, N)
        M (kg, kg m, kg m^2 entries), symmetric positive definite.
    axial_stiffness : scipy.sparse.csr_matrix, shape (N, N)
        The axial part of K (zero for the inextensible theory).
    links : tuple of LinkMesh
    n_rigid : int
        Rigid-body modes of the model: one per joint of stiffness 0.
    spring_dofs : ndarray of int, shape (s,)
        The global DOF that is the twist of each joint spring of nonzero stiffness, in joint
        order: psi of the first node for the shoulder, delta = psi_after - psi_before for a
        joint between links (see the module docstring).
    spring_stiffness : ndarray, shape (s,)
        Their k_T, N m/rad.
    """

    manipulator: Manipulator
    theory: str
    elements: int
    axial: str
    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    axial_stiffness: sp.csr_matrix
    links: tuple[LinkMesh, ...]
    n_rigid: int
    spring_dofs: np.ndarray
    spring_stiffness: np.ndarray

    @property
    def n_dof(self) -> int:
        """Number of global degrees of freedom N."""
        return self.stiffness.shape[0]

    def energy_matrix(self, vectors: np.ndarray, *, part: str = "total") -> np.ndarray:
        """``vectors^T K vectors``, evaluated element by element in deformation coordinates.

        Equal to the assembled product in exact arithmetic; in floating point its relative
        error stays near machine precision times (L/h)^2, where the assembled product's grows as
        (L/h)^4 (see :mod:`fem.elements`).

        Parameters
        ----------
        vectors : ndarray, shape (N, m)
        part : {"total", "axial"}
            The whole stiffness, or its axial part (``vectors^T K_axial vectors``).

        Returns
        -------
        ndarray, shape (m, m)
            Symmetric; twice the strain energies on the diagonal (N m).
        """
        if part not in ("total", "axial"):
            raise ValueError(f"part must be 'total' or 'axial'; got {part!r}")
        return self.energy_matrices(vectors, parts=(part,))[0]

    def energy_matrices(
        self, vectors: np.ndarray, *, parts: tuple[str, ...] = ("total", "axial")
    ) -> tuple[np.ndarray, ...]:
        """:meth:`energy_matrix` of several ``parts`` from one pass over the elements.

        Returns
        -------
        tuple of ndarray, shape (m, m)
            One matrix a part, in the order of ``parts``.
        """
        bad = [p for p in parts if p not in ("total", "axial")]
        if bad:
            raise ValueError(f"parts must be among 'total' and 'axial'; got {bad!r}")
        vectors = np.asarray(vectors, float)
        out = [np.zeros((vectors.shape[1], vectors.shape[1])) for _ in parts]
        for mesh in self.links:
            d = deformation(mesh.local_dofs(vectors), mesh.h)
            for acc, part in zip(out, parts, strict=True):
                k = mesh.k_def if part == "total" else mesh.k_def_axial
                # sum_e d_e^T k d_e as one product of (m, 7E) and (7E, m) matrices
                acc += np.tensordot(d, k @ d, axes=([0, 1], [0, 1]))
        twist = vectors[self.spring_dofs]
        springs = np.einsum("s,sm,sn->mn", self.spring_stiffness, twist, twist)
        for acc, part in zip(out, parts, strict=True):
            if part == "total":
                acc += springs
        return tuple(0.5 * (acc + acc.T) for acc in out)

    def stiffness_action(self, vectors: np.ndarray) -> np.ndarray:
        """``K @ vectors`` from element forces in deformation coordinates.

        Parameters
        ----------
        vectors : ndarray, shape (N, m)

        Returns
        -------
        ndarray, shape (N, m)
        """
        vectors = np.asarray(vectors, float)
        n, m = vectors.shape
        flat_index: list[np.ndarray] = []
        flat_value: list[np.ndarray] = []
        for mesh in self.links:
            s = mesh.k_def @ deformation(mesh.local_dofs(vectors), mesh.h)
            f = deformation_transpose(s, mesh.h)  # local nodal forces, (E, 10, m)
            flat_index.append(mesh.dofs.ravel())
            flat_value.append(mesh.transpose_action(f).reshape(-1, m))
        flat_index.append(self.spring_dofs)
        flat_value.append(self.spring_stiffness[:, None] * vectors[self.spring_dofs])
        index = np.concatenate(flat_index)
        value = np.concatenate(flat_value)
        # The scatter-add of the element forces as the product with the 0/1 matrix S whose
        # column j has its one 1 in the row index[j] (compiled, all m columns in one pass, in
        # the order of the entries); slots that are not DOFs (-1) go to a spare row n, dropped.
        k = len(index)
        index = np.where(index >= 0, index, n).astype(_INDEX)
        gather = sp.csr_matrix(
            (np.ones(k), index, np.arange(k + 1, dtype=np.int64)), shape=(k, n + 1)
        )
        return np.asarray(gather.T @ value)[:n]


#: Index type of the triplets: scipy.sparse keeps 32-bit indices below 2^31 entries, and
#: triplets built in 64 bits would be copied down.
_INDEX = np.int32


class _Triplets:
    """COO triplets collected from blocks of element matrices.

    Blocks shared by a run of elements are kept as (element DOFs, entry positions, values)
    and written once into preallocated triplet arrays by :meth:`matrix`, so no intermediate
    copy of the (millions of) triplets is made.
    """

    def __init__(self) -> None:
        # in the order added: ("shared", dofs (E, g), a (k,), b (k,), values (k,)) for rows
        # dofs[:, a], cols dofs[:, b]; or ("explicit", rows, cols, values)
        self.pieces: list[tuple] = []

    def add(self, dofs: np.ndarray, transform: np.ndarray, local: np.ndarray) -> None:
        """Add ``transform^T local transform`` of every element at its ``dofs``.

        dofs (E, g), transform (E, d, g), local (E, d, d) or (1, d, d) for a matrix shared by
        all E elements. A shared matrix is transformed once per run of equal transforms
        (:func:`transform_runs`) instead of once per element.
        """
        dofs = dofs.astype(_INDEX, copy=False)
        if local.shape[0] != 1 or len(dofs) == 1:
            self._add_blocks(dofs, np.swapaxes(transform, 1, 2) @ local @ transform)
            return
        valid = dofs >= 0
        # Runs of equal transforms that also agree on which slots are DOFs: within one, the
        # block and the entries to keep are the same for every element.
        runs = np.union1d(
            transform_runs(transform),
            np.flatnonzero(np.any(valid[1:] != valid[:-1], axis=1)) + 1,
        )
        for start, stop in _run_bounds(runs, len(dofs)):
            t = transform[start : start + 1]
            block = (np.swapaxes(t, 1, 2) @ local @ t)[0]
            a, b = np.nonzero(block * np.outer(valid[start], valid[start]))
            self.pieces.append(("shared", dofs[start:stop], a, b, block[a, b]))

    def _add_blocks(self, dofs: np.ndarray, block: np.ndarray) -> None:
        rows = np.broadcast_to(dofs[:, :, None], block.shape)
        cols = np.broadcast_to(dofs[:, None, :], block.shape)
        keep = (rows >= 0) & (cols >= 0) & (block != 0.0)
        self.pieces.append(("explicit", rows[keep], cols[keep], block[keep]))

    @staticmethod
    def _count(piece: tuple) -> int:
        if piece[0] == "shared":
            return piece[1].shape[0] * len(piece[2])
        return len(piece[3])

    def matrix(self, n: int) -> sp.csr_matrix:
        total = sum(self._count(p) for p in self.pieces)
        if total == 0:
            return sp.csr_matrix((n, n))
        rows = np.empty(total, dtype=_INDEX)
        cols = np.empty(total, dtype=_INDEX)
        vals = np.empty(total)
        pos = 0
        # Triplets in the order added, element by element, entries row-major: the order of
        # the duplicates' sums does not depend on how a block was stored.
        for piece in self.pieces:
            stop = pos + self._count(piece)
            if piece[0] == "shared":
                _, dofs, a, b, v = piece
                shape = (dofs.shape[0], len(a))
                np.take(dofs, a, axis=1, out=rows[pos:stop].reshape(shape))
                np.take(dofs, b, axis=1, out=cols[pos:stop].reshape(shape))
                vals[pos:stop].reshape(shape)[...] = v
            else:
                _, rows[pos:stop], cols[pos:stop], vals[pos:stop] = piece
            pos = stop
        a = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
        # transform^T k transform is symmetric up to the order of the sums: make it exact.
        sym = (a + a.T).tocsr()
        sym.data *= 0.5
        return sym


def check_elements(elements: int) -> int:
    """Return ``elements`` if it is an integer >= 1, else raise ``ValueError``."""
    if isinstance(elements, bool) or not isinstance(elements, int | np.integer) or elements < 1:
        raise ValueError(f"elements must be an integer >= 1 (elements per link); got {elements!r}")
    return int(elements)


def assemble(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    elements: int,
    axial: str = "quadratic",
) -> FemModel:
    """Assemble the sparse K and M of ``manipulator`` with ``elements`` elements a link.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    elements : int
        Elements per link, >= 1 (equal lengths on each link).
    axial : {"quadratic", "linear"}
        Axial field of the elements; ``"linear"`` (the plain bar, O(h^2) in frequency) exists to
        show what the quadratic field buys. Ignored by the inextensible theory.

    Returns
    -------
    FemModel

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import numpy as np
    >>> from fem import assemble
    >>> model = assemble(arm, theory="euler-bernoulli", elements=4)
    >>> model.n_dof, model.stiffness.shape, model.n_rigid
    (16, (16, 16), 0)
    >>> bool(abs(model.stiffness - model.stiffness.T).max() == 0)  # K is symmetric
    True
    """
    check_theory(theory)
    ne = check_elements(elements)
    if axial not in AXIAL_FIELDS:
        raise ValueError(f"axial must be one of {', '.join(AXIAL_FIELDS)}; got {axial!r}")
    if theory == "inextensible":
        meshes, n_dof = _inextensible_meshes(manipulator, ne)
    else:
        meshes, n_dof = _extensible_meshes(manipulator, ne, theory=theory, axial=axial)

    k_trip, m_trip, kax_trip = _Triplets(), _Triplets(), _Triplets()
    with_kdef = []
    for link, mesh in zip(manipulator.links, meshes, strict=True):
        # The elements of a link are equal: one set of element matrices serves them all.
        em = element_matrices(link, np.array([mesh.h]), theory=theory, axial=axial)
        transform = mesh.transform
        if theory == "inextensible":
            # Zero on the constrained subspace (every node of the link has the same U).
            k_link = em.bending_stiffness
            k_axial = np.zeros_like(em.axial_stiffness)
        else:
            k_link = em.stiffness
            k_axial = em.axial_stiffness
            kax_trip.add(mesh.dofs, transform, k_axial)
        k_trip.add(mesh.dofs, transform, k_link)
        m_trip.add(mesh.dofs, transform, em.mass)
        k_def = k_link[0][np.ix_(DEFORMATION_DOFS, DEFORMATION_DOFS)].copy()
        k_def_axial = k_axial[0][np.ix_(DEFORMATION_DOFS, DEFORMATION_DOFS)].copy()
        with_kdef.append(dataclasses.replace(mesh, k_def=k_def, k_def_axial=k_def_axial))
        # The body at the distal end: translation and rotation of the last node of the link.
        body = np.zeros((1, N_LOCAL, N_LOCAL))
        body[0, [3, 4, 5], [3, 4, 5]] = (link.tip_mass, link.tip_mass, link.tip_inertia)
        m_trip.add(mesh.dofs[-1:], transform[-1:], body)

    meshes = with_kdef
    # Joint springs, each on the one DOF that is its twist (psi at the shoulder, else delta).
    sprung = [i for i, joint in enumerate(manipulator.joints) if _is_spring(joint)]
    slot = _first_rotation_slot(theory)
    spring_dofs = np.array([meshes[i].dofs[0, slot] for i in sprung], dtype=int)
    spring_k = np.array([float(manipulator.joints[i].stiffness) for i in sprung])
    k_trip.add(spring_dofs[:, None], np.ones((len(spring_dofs), 1, 1)), spring_k[:, None, None])

    return FemModel(
        manipulator=manipulator,
        theory=theory,
        elements=ne,
        axial=axial,
        stiffness=k_trip.matrix(n_dof),
        mass=m_trip.matrix(n_dof),
        axial_stiffness=kax_trip.matrix(n_dof),
        links=tuple(meshes),
        n_rigid=manipulator.n_pins,
        spring_dofs=spring_dofs,
        spring_stiffness=spring_k.astype(float),
    )


def _first_rotation_slot(theory: str) -> int:
    """Position of psi_a (the first node's rotation) among an element's global DOFs."""
    return 1 if theory == "inextensible" else 2


def _is_spring(joint: Joint) -> bool:
    """True for an elastic joint of nonzero stiffness (a pin has no spring)."""
    return not joint.is_rigid and joint.stiffness > 0.0


def _rotation(angle: float) -> np.ndarray:
    """Local (u, v) = R (global u, v) for a link at absolute angle ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, s], [-s, c]])


def _extensible_meshes(
    manipulator: Manipulator, ne: int, *, theory: str, axial: str
) -> tuple[list, int]:
    """Meshes with global (u, v, psi) at every node and the used bubbles inside each element.

    Element global DOFs: (u_a, v_a, psi_a, u_b, v_b, psi_b, a, c1, c2, c3, psi_before), -1 where
    unused. psi_before is used by the first element of a link that starts at a joint spring
    only: there psi_a is delta and the element's rotation at its first node is psi_a +
    psi_before (see the module docstring). Numbering along each link: the element's bubbles,
    then its second node.
    """
    used = used_dofs(theory, axial)
    bubbles = np.flatnonzero(used[6:]) + 6
    nb = len(bubbles)
    per_element = nb + 3
    meshes: list[LinkMesh] = []
    counter = 0
    last_node = None  # global (u, v, psi) of the distal node of the previous link
    e = np.arange(ne)
    for i, (link, joint) in enumerate(zip(manipulator.links, manipulator.joints, strict=True)):
        first = np.full(3, -1)
        if i > 0:
            first[:2] = last_node[:2]
        if i > 0 and joint.is_rigid:
            first[2] = last_node[2]
        elif joint.stiffness is not None:
            first[2] = counter  # a rotation of its own: psi (shoulder), delta or psi after (pin)
            counter += 1
        base = counter + per_element * e
        counter += per_element * ne
        nodes = np.empty((ne + 1, 3), dtype=int)
        nodes[0] = first
        nodes[1:] = (base + nb)[:, None] + np.arange(3)[None, :]
        dofs = np.full((ne, N_LOCAL + 1), -1, dtype=int)
        dofs[:, 0:3] = nodes[:-1]
        dofs[:, 3:6] = nodes[1:]
        dofs[:, bubbles] = base[:, None] + np.arange(nb)[None, :]
        r = _rotation(float(manipulator.absolute_angles[i]))
        transform = np.zeros((ne, N_LOCAL, N_LOCAL + 1))
        transform[:, :, :N_LOCAL] = np.eye(N_LOCAL)
        transform[:, 0:2, 0:2] = r
        transform[:, 3:5, 3:5] = r
        if i > 0 and _is_spring(joint):
            dofs[0, N_LOCAL] = last_node[2]
            transform[0, 2, N_LOCAL] = 1.0
        h = link.length / ne
        meshes.append(
            LinkMesh(
                length=link.length,
                n_elements=ne,
                h=h,
                phi=float(shear_parameter(link, np.array(h), theory)),
                dofs=dofs,
                transform=transform,
            )
        )
        last_node = nodes[-1]
    return meshes, counter


def _inextensible_meshes(manipulator: Manipulator, ne: int) -> tuple[list, int]:
    """Meshes of axially rigid links (see the module docstring).

    Element global DOFs of link i: (v_a, psi_a, v_b, psi_b, w(O_2), ..., w(O_i), psi_before),
    where v is the transverse displacement in the link's frame, w(O_j) that of the distal node
    of link j-1, and psi_before, as in :func:`_extensible_meshes`, the rotation of link i-1's end
    that the first element adds to its psi_a = delta when link i starts at a joint spring.
    """
    meshes: list[LinkMesh] = []
    counter = 0
    joint_w: list[int] = []  # global DOF of w(O_2), w(O_3), ...
    a_prev = np.zeros(0)  # U_{i-1} as a combination of joint_w
    last_psi = -1
    e = np.arange(ne)
    for i, (link, joint) in enumerate(zip(manipulator.links, manipulator.joints, strict=True)):
        theta = joint.angle
        if i == 0:
            a = np.zeros(0)
            v_first = np.zeros(0)
        else:
            jw = np.zeros(i)
            jw[-1] = 1.0
            padded = np.append(a_prev, 0.0)
            a = math.cos(theta) * padded + math.sin(theta) * jw
            v_first = -math.sin(theta) * padded + math.cos(theta) * jw
        if i > 0 and joint.is_rigid:
            psi_first = last_psi
        elif joint.stiffness is not None:
            psi_first = counter
            counter += 1
        else:
            psi_first = -1
        base = counter + 2 * e  # node e+1: (v, psi)
        counter += 2 * ne
        g = 5 + len(joint_w)
        dofs = np.full((ne, g), -1, dtype=int)
        dofs[1:, 0] = base[:-1]
        dofs[0, 1] = psi_first
        dofs[1:, 1] = base[:-1] + 1
        dofs[:, 2] = base
        dofs[:, 3] = base + 1
        dofs[:, 4 : g - 1] = joint_w
        transform = np.zeros((ne, N_LOCAL, g))
        transform[:, 0, 4 : g - 1] = a  # u_a = U_i
        transform[:, 3, 4 : g - 1] = a  # u_b = U_i
        transform[1:, 1, 0] = 1.0  # v_a of elements after the first: the node's own DOF
        transform[0, 1, 4 : g - 1] = v_first  # v_a of the first element: from the joint's motion
        transform[:, 2, 1] = 1.0
        transform[:, 4, 2] = 1.0
        transform[:, 5, 3] = 1.0
        if i > 0 and _is_spring(joint):
            dofs[0, g - 1] = last_psi
            transform[0, 2, g - 1] = 1.0  # psi_a = delta + psi_before
        meshes.append(
            LinkMesh(
                length=link.length,
                n_elements=ne,
                h=link.length / ne,
                phi=0.0,
                dofs=dofs,
                transform=transform,
            )
        )
        joint_w.append(int(base[-1]))
        last_psi = int(base[-1] + 1)
        a_prev = a
    return meshes, counter
