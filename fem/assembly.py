"""Assembly of the sparse stiffness and mass matrices of a manipulator, in coordinates relative
to each link's rigid motion.

Coordinates. Every link i carries a frame that moves rigidly with its proximal end O_i: its
motion rho_i = (a_i, b_i, beta_i) is the axial and transverse translation of O_i in the link's
own axes and the rotation of its first cross-section (docs/FORMULATION.md (E.6)). The global
DOFs of link i are the
displacements of its nodes *relative to that frame* (the link is a cantilever clamped to its
frame: the first node has no DOFs of its own) and the bubbles of its elements, plus, at a joint
spring or a pin, the joint's twist delta_i. The local DOFs of an element (see
:mod:`fem.elements`) are its relative DOFs plus the rigid field of the frame,
``u = a, v = b + beta x, psi = beta``. The frames follow one another along the chain::

    rho_1 = (0, 0, delta_1)                          (delta_1 = 0 at a clamped shoulder)
    rho_{i+1} = Q(theta_{i+1}) (a_i + u_i(L), b_i + beta_i L_i + v_i(L), beta_i + psi_i(L))
                + (0, 0, delta_{i+1})                (delta = 0 at a rigid joint)

with Q(theta) the change from link i's axes to link i+1's and u_i(L), v_i(L), psi_i(L) the
relative DOFs of link i's last node: each rho_i is a fixed combination (:attr:`LinkMesh.frame`)
of the twists and last-node DOFs of the links before it.

Why. An element's strain energy vanishes on rigid motions, so a link's stiffness acts on its
relative DOFs only: K is block diagonal, one cantilever block per link and one 1 x 1 block
k_T per joint spring, and no entry ever sums the stiffness of two links. In absolute nodal
coordinates a stiff link's element matrices (E I / h^3, up to 1e10 times a soft neighbour's)
share the DOFs of its rigid motion with the soft links, and the rounding of their sums
(~1e-16 of the stiff entries) swamps what the soft links contribute there: a tube carrying a
mass through a stiff arm (E I ratio 1e8) came out 12 % high, a soft link carrying a thick one
drifted with refinement, and pinned arms met rigid-body eigenvalues of 4e-4 (rad/s)^2. Here a
pin's twist has no stiffness at all, so the rigid-body modes are exactly the pins' twists
(:mod:`fem.spectrum` deflates them), and each block keeps the conditioning of a lone
cantilever. The price is in M: the rigid field couples each link's DOFs with the twists and
last-node DOFs of every link before it (a few dense columns per link).

The change of coordinates from the absolute nodal DOFs is linear and invertible within the same
finite-element space, so eigenvalues and modes are those of the usual assembly (conforming,
upper bounds, h^4).

Inextensible links: the relative axial displacement is zero at every node (the link does not
stretch), so a link moves axially only with its frame, U_i = a_i for every point
(docs/FORMULATION.md (F.11)), and the
nodes carry (v, psi) only. The axial strain energy is identically zero there; the consistent
axial mass summed over the link gives rho S L_i a_i^2 / 2, the rigid axial translation's
kinetic energy.

Joint springs: a spring acts on the twist delta_i alone, k_T delta_i^2 / 2, a diagonal entry
(the frames satisfy the section conditions docs/FORMULATION.md (C.1, C.2, C.3, C.5, C.6) exactly)
(never k_T [[1, -1], [-1, 1]] on two absolute rotations, whose difference would lose
log10(k_T h / (E I)) digits). The body M_i, J_i sits on the last node of link i.

Global DOFs are numbered link by link (a twist, then the nodes, each element's bubbles before
its second node), so that K is banded.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Sequence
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
from flexmodes.caching import pure_cache
from flexmodes.model import Link, Manipulator, check_theory

#: Local slots of an element's nodal DOFs (u, v, psi at its first, then its second node).
_NODE_A = (0, 1, 2)
_NODE_B = (3, 4, 5)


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
    dofs : ndarray of int, shape (E, 10)
        The global DOF of each local slot's displacement relative to the link's frame
        (:mod:`fem.elements` order); -1 where there is none (the first node, unused bubbles,
        the axial slots of an inextensible link).
    frame_dofs : ndarray of int, shape (z,)
        The global DOFs the frame motion rho_i depends on (twists and last-node DOFs of the
        links before, and this link's own twist).
    frame : ndarray, shape (3, z)
        rho_i = (a_i, b_i, beta_i) = ``frame @ q[frame_dofs]`` (m, m, rad).
    tip_dofs : ndarray of int, shape (3,)
        Global DOFs of the relative (u, v, psi) of the last node; -1 where there is none.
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
    frame_dofs: np.ndarray
    frame: np.ndarray
    tip_dofs: np.ndarray
    k_def: np.ndarray
    k_def_axial: np.ndarray

    @functools.cached_property
    def starts(self) -> np.ndarray:
        """Abscissa of each element's first node, m, shape (E,)."""
        return self.h * np.arange(self.n_elements)

    def relative_dofs(self, vectors: np.ndarray, elements: np.ndarray | None = None) -> np.ndarray:
        """Local element DOFs relative to the link's frame (zero in the slots without a DOF).

        Parameters
        ----------
        vectors : ndarray, shape (N, m)
        elements : ndarray of int, shape (P,), optional
            Only these elements (default: all, in order).

        Returns
        -------
        ndarray, shape (E, 10, m), or (P, 10, m) with ``elements``
        """
        dofs = self.dofs if elements is None else self.dofs[elements]
        return _gather(np.asarray(vectors, float), dofs)

    def frame_motion(self, vectors: np.ndarray) -> np.ndarray:
        """rho_i = (a_i, b_i, beta_i) of each vector, shape (3, m)."""
        vectors = np.asarray(vectors, float)
        return self.frame @ vectors[self.frame_dofs]

    def local_dofs(self, vectors: np.ndarray, elements: np.ndarray | None = None) -> np.ndarray:
        """Local element DOFs (in the link's axes, absolute) of global DOF vectors.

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
        out = self.relative_dofs(vectors, elements)
        a, b, beta = self.frame_motion(vectors)
        x_a = self.starts if elements is None else self.starts[np.asarray(elements)]
        for slots, x in ((_NODE_A, x_a), (_NODE_B, x_a + self.h)):
            out[:, slots[0]] += a
            out[:, slots[1]] += b + x[:, None] * beta
            out[:, slots[2]] += beta
        return out

    def local_transpose(self, forces: np.ndarray, n_dof: int) -> np.ndarray:
        """The transpose of :meth:`local_dofs`: local element forces to generalised forces on
        the global DOFs (the relative DOFs' own and, through the frame, the DOFs of the
        links before).

        Parameters
        ----------
        forces : ndarray, shape (E, 10, m)
            Forces on every element's local DOFs (N, N m), in the link's axes.
        n_dof : int
            N, the model's number of DOFs.

        Returns
        -------
        ndarray, shape (N, m)
        """
        forces = np.asarray(forces, float)
        out = np.zeros((n_dof, forces.shape[2]))
        valid = self.dofs >= 0
        np.add.at(out, self.dofs[valid], forces[valid])
        rho = np.zeros((3, forces.shape[2]))
        for slots, x in ((_NODE_A, self.starts), (_NODE_B, self.starts + self.h)):
            rho[0] += forces[:, slots[0]].sum(axis=0)
            rho[1] += forces[:, slots[1]].sum(axis=0)
            rho[2] += forces[:, slots[2]].sum(axis=0) + x @ forces[:, slots[1]]
        np.add.at(out, self.frame_dofs, self.frame.T @ rho)
        return out


def _gather(vectors: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """``vectors[dofs]``, shape (*dofs.shape, m), with zeros where a slot is -1 (not a DOF):
    one fancy index into the vectors with a row of zeros appended, which index -1 reads
    (a masked fill afterwards cost twice the gather)."""
    padded = np.empty((len(vectors) + 1, *vectors.shape[1:]))
    padded[:-1] = vectors
    padded[-1] = 0.0
    return padded[dofs]


@dataclass(frozen=True, eq=False)
class FemModel:
    """The assembled finite-element model of a manipulator.

    Attributes
    ----------
    manipulator : Manipulator
    theory : str
    elements : tuple of int
        Elements on each link.
    axial : str
        Axial field of the elements, ``"quadratic"`` or ``"linear"``.
    stiffness : scipy.sparse.csr_matrix, shape (N, N)
        K (N/m, N, N m entries), symmetric positive semi-definite, block diagonal (one block
        a link, one 1 x 1 block a joint spring); the rows of a pin's twist are empty.
    axial_stiffness : scipy.sparse.csr_matrix, shape (N, N)
        The axial part of K (zero for the inextensible theory).
    links : tuple of LinkMesh
    spring_dofs : ndarray of int, shape (s,)
        The twist delta of each joint spring of nonzero stiffness, in joint order.
    spring_stiffness : ndarray, shape (s,)
        Their k_T, N m/rad.
    pin_dofs : ndarray of int, shape (r,)
        The twist of each pin (k_T = 0), in joint order: each spans one rigid-body mode.
    local_mass : scipy.sparse.csr_matrix, shape (A, A)
        The mass in absolute local DOFs: (u, v, psi) of every node in its link's axes (the
        first node of each link included) and the bubbles; block diagonal, banded, positive
        definite (kg, kg m, kg m^2 entries).
    selection, rigid_fields, frames : scipy.sparse.csr_matrix
        The map W from global to absolute local DOFs, ``W = selection + rigid_fields @
        frames``: ``frames`` (3n, N) gives every link's frame motion rho_i, ``rigid_fields``
        (A, 3n) its rigid field at the nodes (u = a, v = b + beta x, psi = beta), and
        ``selection`` (A, N) adds the relative DOFs.
    fixed : PostureFree or None
        The part of the model that does not depend on the joint angles (the matrices above
        but ``frames`` are its own), shared by every posture of the arm; what the solver
        derives from it alone (the factorisations of K and M_local) it keeps with it.

    Notes
    -----
    M = W^T M_local W. The solver applies it in that factored form (:meth:`mass_action`): a
    heavy body that stays nearly at rest in a mode while the links carrying it move has a
    small absolute motion W q that is a difference of large frame motions, and only the
    factored form forms that difference before multiplying by the body's mass. The assembled
    :attr:`mass` sums such large products entry by entry and loses the difference to rounding
    (5e-4 of a light link's mode below a 2.5e4 kg body was seen).
    """

    manipulator: Manipulator
    theory: str
    elements: tuple[int, ...]
    axial: str
    stiffness: sp.csr_matrix
    axial_stiffness: sp.csr_matrix
    links: tuple[LinkMesh, ...]
    spring_dofs: np.ndarray
    spring_stiffness: np.ndarray
    pin_dofs: np.ndarray
    local_mass: sp.csr_matrix
    selection: sp.csr_matrix
    rigid_fields: sp.csr_matrix
    frames: sp.csr_matrix
    fixed: PostureFree | None = None

    @property
    def n_dof(self) -> int:
        """Number of global degrees of freedom N."""
        return self.stiffness.shape[0]

    @property
    def n_rigid(self) -> int:
        """Rigid-body modes of the model: one per pin (the mobility of the open chain)."""
        return len(self.pin_dofs)

    def absolute(self, vectors: np.ndarray) -> np.ndarray:
        """W q: the absolute local DOFs of global DOF vectors, shape (A, m) or (A,)."""
        return self.selection @ vectors + self.rigid_fields @ (self.frames @ vectors)

    def absolute_transpose(self, forces: np.ndarray) -> np.ndarray:
        """W^T f: generalised forces on the global DOFs, shape (N, m) or (N,)."""
        selection_t, frames_t, rigid_fields_t = self._transposes
        return selection_t @ forces + frames_t @ (rigid_fields_t @ forces)

    @functools.cached_property
    def _transposes(self) -> tuple[sp.spmatrix, sp.spmatrix, sp.spmatrix]:
        # the transposed views (CSC, sharing the arrays), made once: the solver applies W^T
        # on every iteration, and making a view costs more than the product at small sizes
        return self.selection.T, self.frames.T, self.rigid_fields.T

    def mass_action(self, vectors: np.ndarray) -> np.ndarray:
        """``M @ vectors`` as W^T (M_local (W vectors)) (see the class notes).

        Parameters
        ----------
        vectors : ndarray, shape (N, m) or (N,)

        Returns
        -------
        ndarray, same shape
        """
        return self.absolute_transpose(self.local_mass @ self.absolute(vectors))

    @functools.cached_property
    def motion(self) -> sp.csr_matrix:
        """W, shape (A, N), assembled."""
        return (self.selection + self.rigid_fields @ self.frames).tocsr()

    @functools.cached_property
    def mass(self) -> sp.csr_matrix:
        """M = W^T M_local W, shape (N, N), assembled (see the class notes for its rounding),
        symmetric positive definite (kg, kg m, kg m^2 entries)."""
        w = self.motion
        m = (w.T @ self.local_mass @ w).tocsr()
        return ((m + m.T) * 0.5).tocsr()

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
            d = deformation(mesh.relative_dofs(vectors), mesh.h)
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

    def link_energies(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Twice the strain energy of each link in each vector, total and axial, N m.

        Joint springs are left out.

        Parameters
        ----------
        vectors : ndarray, shape (N, m)

        Returns
        -------
        total, axial : ndarray, shape (n, m)
        """
        vectors = np.asarray(vectors, float)
        total = np.empty((len(self.links), vectors.shape[1]))
        axial = np.empty_like(total)
        for i, mesh in enumerate(self.links):
            d = deformation(mesh.relative_dofs(vectors), mesh.h)
            # k d as one broadcast matrix product (a three-operand einsum loops in C over
            # every index combination, seven times slower)
            total[i] = np.einsum("eam,eam->m", d, mesh.k_def @ d)
            axial[i] = np.einsum("eam,eam->m", d, mesh.k_def_axial @ d)
        return total, axial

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
        flat_value: list[np.ndarray] = []
        for mesh in self.links:
            s = mesh.k_def @ deformation(mesh.relative_dofs(vectors), mesh.h)
            f = deformation_transpose(s, mesh.h)  # local nodal forces, (E, 10, m)
            flat_value.append(f.reshape(-1, m))
        flat_value.append(self.spring_stiffness[:, None] * vectors[self.spring_dofs])
        value = np.concatenate(flat_value)
        if self.fixed is not None:
            scatter = self.fixed.scatter
        else:
            scatter = _scatter(_force_slots(self.links, self.spring_dofs), n)
        return np.asarray(scatter @ value)[:n]


def _force_slots(links: Sequence[LinkMesh], spring_dofs: np.ndarray) -> np.ndarray:
    """The DOF of each element force slot, link by link, then of each spring (-1: none)."""
    return np.concatenate([*(mesh.dofs.ravel() for mesh in links), spring_dofs])


def _scatter(index: np.ndarray, n: int) -> sp.csr_matrix:
    """The scatter-add of forces at slots ``index`` onto n DOFs, as the 0/1 matrix S^T whose
    row i has a 1 in every column j with index[j] = i (compiled, all columns of the forces in
    one pass, in the order of the entries); slots that are not DOFs (-1) go to a spare row n,
    dropped. Shape (n + 1, len(index))."""
    k = len(index)
    rows = np.where(index >= 0, index, n).astype(_INDEX)
    gather = sp.csr_matrix((np.ones(k), rows, np.arange(k + 1, dtype=np.int64)), shape=(k, n + 1))
    return gather.T


#: Index type of the triplets: scipy.sparse keeps 32-bit indices below 2^31 entries, and
#: triplets built in 64 bits would be copied down.
_INDEX = np.int32


class _Triplets:
    """COO triplets collected from element matrices and dense coupling blocks.

    Element matrices shared by a run of elements are kept as (element DOFs, entry positions,
    values) and written once into preallocated triplet arrays by :meth:`matrix`, so no
    intermediate copy of the (millions of) triplets is made.
    """

    def __init__(self) -> None:
        # in the order added: ("shared", dofs (E, g), a (k,), b (k,), values (k,)) for rows
        # dofs[:, a], cols dofs[:, b]; or ("explicit", rows, cols, values)
        self.pieces: list[tuple] = []

    def add_shared(self, dofs: np.ndarray, local: np.ndarray) -> None:
        """Add the matrix ``local`` (g, g) of every element at its ``dofs`` (E, g)."""
        dofs = dofs.astype(_INDEX, copy=False)
        valid = dofs >= 0
        # Runs of elements that agree on which slots are DOFs: within one, the entries to keep
        # are the same for every element.
        change = np.flatnonzero(np.any(valid[1:] != valid[:-1], axis=1)) + 1
        bounds = [0, *change.tolist(), len(dofs)]
        for start, stop in itertools.pairwise(bounds):
            a, b = np.nonzero(local * np.outer(valid[start], valid[start]))
            self.pieces.append(("shared", dofs[start:stop], a, b, local[a, b]))

    def add_block(self, rows: np.ndarray, cols: np.ndarray, block: np.ndarray) -> None:
        """Add the dense ``block`` (len(rows), len(cols)) at ``rows`` x ``cols`` (-1 dropped)."""
        r = np.broadcast_to(np.asarray(rows, _INDEX)[:, None], block.shape)
        c = np.broadcast_to(np.asarray(cols, _INDEX)[None, :], block.shape)
        keep = (r >= 0) & (c >= 0) & (block != 0.0)
        self.pieces.append(("explicit", r[keep], c[keep], block[keep]))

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
        if total > PATTERN_CACHE_MAX:
            a = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
            # The blocks are symmetric up to the order of the sums: make it exact.
            sym = (a + a.T).tocsr()
            sym.data *= 0.5
            return sym
        # The same matrix from the pattern of these triplets (cached: a model's pattern
        # depends on its mesh and joints only), the duplicates summed in triplet order and
        # the result made exactly symmetric, (a_ij + a_ji) / 2, with exact zeros dropped as
        # scipy's sum would drop them.
        pattern = _cached_pattern(n, rows.tobytes(), cols.tobytes())
        data = np.bincount(pattern.slots, weights=vals, minlength=len(pattern.rows))
        data = 0.5 * (data + data[pattern.mirror])
        keep = data != 0.0
        if keep.all():
            return _csr_rows(data, pattern.columns.copy(), pattern.per_row, (n, n))
        per_row = np.bincount(pattern.rows[keep], minlength=n)
        return _csr_rows(data[keep], pattern.columns[keep], per_row, (n, n))


#: Triplet sets up to this many entries (a model of some 3000 DOFs) take their CSR pattern
#: from a cache (:func:`_cached_pattern`, at most :data:`PATTERN_CACHE_SIZE` of them, about
#: 1.5 MB each at the limit); larger ones go through scipy's COO conversion, whose cost is
#: then the arithmetic, and whose pattern would hold as much memory as the model.
PATTERN_CACHE_MAX = 50_000
PATTERN_CACHE_SIZE = 32


@dataclass(frozen=True, eq=False)
class _Pattern:
    """Where triplets (rows, cols) land in the CSR arrays of the symmetric matrix they
    assemble (the union of their positions and the transposed ones).

    Attributes
    ----------
    slots : ndarray of int, shape (T,)
        The entry of each triplet.
    rows, columns : ndarray of int, shape (nnz,)
        Row and column of each entry, in CSR order.
    per_row : ndarray of int, shape (n,)
        Entries of each row.
    mirror : ndarray of int, shape (nnz,)
        The entry (j, i) of each entry (i, j).
    """

    slots: np.ndarray
    rows: np.ndarray
    columns: np.ndarray
    per_row: np.ndarray
    mirror: np.ndarray


def _pattern(n: int, rows: np.ndarray, cols: np.ndarray) -> _Pattern:
    key = rows.astype(np.int64) * n + cols
    positions = np.unique(np.concatenate([key, cols.astype(np.int64) * n + rows]))
    r, c = np.divmod(positions, n)
    out = _Pattern(
        slots=np.searchsorted(positions, key),
        rows=r,
        columns=c.astype(_INDEX),
        per_row=np.bincount(r, minlength=n),
        mirror=np.searchsorted(positions, c * n + r),
    )
    for a in (out.slots, out.rows, out.columns, out.per_row, out.mirror):
        a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=PATTERN_CACHE_SIZE)
def _cached_pattern(n: int, rows: bytes, cols: bytes) -> _Pattern:
    """:func:`_pattern` of the triplet positions given as the bytes of int32 arrays: a pure
    function of them, its arrays read-only."""
    return _pattern(n, np.frombuffer(rows, dtype=_INDEX), np.frombuffer(cols, dtype=_INDEX))


def check_elements(elements: int | Sequence[int], n_links: int | None = None) -> tuple[int, ...]:
    """Elements per link as a tuple, from one integer >= 1 or one per link; else ``ValueError``.

    Parameters
    ----------
    elements : int or sequence of int
    n_links : int, optional
        Number of links; an integer is repeated that many times (default: one).
    """

    def bad(value: object) -> bool:
        return bool(isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1)

    n = 1 if n_links is None else n_links
    if isinstance(elements, Sequence) and not isinstance(elements, str):
        if len(elements) != n or any(bad(e) for e in elements):
            raise ValueError(
                f"elements must be an integer >= 1 or one such integer per link ({n}); "
                f"got {elements!r}"
            )
        return tuple(int(e) for e in elements)
    if bad(elements):
        raise ValueError(f"elements must be an integer >= 1 (elements per link); got {elements!r}")
    return (int(elements),) * n


def assemble(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    elements: int | Sequence[int],
    axial: str = "quadratic",
) -> FemModel:
    """Assemble the sparse K and M of ``manipulator``.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    elements : int or sequence of int
        Elements per link, >= 1 (equal lengths on each link): one number for every link, or
        one a link.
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
    counts = check_elements(elements, manipulator.n_links)
    if axial not in AXIAL_FIELDS:
        raise ValueError(f"axial must be one of {', '.join(AXIAL_FIELDS)}; got {axial!r}")
    joints = tuple(joint.stiffness for joint in manipulator.joints)
    key = (manipulator.links, joints, counts, theory, axial)
    small = _triplet_count(theory, axial, counts) <= PATTERN_CACHE_MAX
    fixed = _posture_free(*key) if small else _posture_free_part(*key, shared=False)
    extensible = theory != "inextensible"
    node_slots = np.array([0, 1, 2] if extensible else [1, 2])
    frame_counts: list[np.ndarray] = []  # F: entries of each frame row
    frame_cols: list[np.ndarray] = []
    frame_values: list[np.ndarray] = []
    meshes: list[LinkMesh] = []
    # rho of the next link's frame before its own twist: (3, z) over the DOFs in `chain`
    carried = np.zeros((3, 0))
    chain: list[int] = []
    for i, link in enumerate(fixed.links):
        if fixed.twists[i] >= 0:
            carried = np.hstack([carried, [[0.0], [0.0], [1.0]]])
            chain.append(int(fixed.twists[i]))
        frame = carried
        frame_dofs = np.array(chain, dtype=int)
        meshes.append(dataclasses.replace(link, frame_dofs=frame_dofs, frame=frame))
        nonzero = frame != 0.0
        frame_counts.append(nonzero.sum(axis=1))
        frame_cols.append(np.broadcast_to(frame_dofs, frame.shape)[nonzero])
        frame_values.append(frame[nonzero])

        # The next frame: Q(theta) (a + u(L), b + beta L + v(L), beta + psi(L)).
        c, s = math.cos(_next_angle(manipulator, i)), math.sin(_next_angle(manipulator, i))
        q = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        transport = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, link.length], [0.0, 0.0, 1.0]])
        tip = link.tip_dofs[node_slots]
        carried = np.hstack([q @ transport @ frame, q[:, node_slots]])
        chain = [*chain, *tip.tolist()]

    n_frames = 3 * manipulator.n_links
    return FemModel(
        manipulator=manipulator,
        theory=theory,
        elements=counts,
        axial=axial,
        stiffness=fixed.stiffness,
        axial_stiffness=fixed.axial_stiffness,
        links=tuple(meshes),
        spring_dofs=fixed.spring_dofs,
        spring_stiffness=fixed.spring_stiffness,
        pin_dofs=fixed.pin_dofs,
        local_mass=fixed.local_mass,
        selection=fixed.selection,
        rigid_fields=fixed.rigid_fields,
        frames=_csr_rows(
            np.concatenate(frame_values),
            np.concatenate(frame_cols),
            np.concatenate(frame_counts),
            (n_frames, fixed.stiffness.shape[0]),
        ),
        fixed=fixed,
    )


def _triplet_count(theory: str, axial: str, counts: tuple[int, ...]) -> int:
    """Triplets of the stiffness of a mesh of ``counts`` elements a link (an upper bound of
    each matrix's), which sets whether its posture-free part is cached."""
    used = int(used_dofs(theory, axial).sum())
    return used * used * int(sum(counts))


@dataclass(frozen=True, eq=False)
class PostureFree:
    """The part of a model that does not depend on the joint angles: the matrices in
    coordinates relative to each link's frame, and the meshes without their frames.

    Attributes
    ----------
    stiffness, axial_stiffness, local_mass, selection, rigid_fields : scipy.sparse.csr_matrix
        As :class:`FemModel`'s (read-only arrays).
    links : tuple of LinkMesh
        The meshes, their ``frame_dofs`` and ``frame`` empty.
    twists : ndarray of int, shape (n_links,)
        The twist DOF of each joint, -1 for a rigid one.
    spring_dofs, spring_stiffness, pin_dofs : ndarray
        As :class:`FemModel`'s.
    shared : bool
        Whether it is kept in the cache (a model of at most :data:`PATTERN_CACHE_MAX`
        triplets) and shared by the models of every posture; what the solver derives from it
        alone may then be kept too (:mod:`fem.spectrum`).
    """

    stiffness: sp.csr_matrix
    axial_stiffness: sp.csr_matrix
    local_mass: sp.csr_matrix
    selection: sp.csr_matrix
    rigid_fields: sp.csr_matrix
    links: tuple[LinkMesh, ...]
    twists: np.ndarray
    spring_dofs: np.ndarray
    spring_stiffness: np.ndarray
    pin_dofs: np.ndarray
    shared: bool = False

    @functools.cached_property
    def scatter(self) -> sp.spmatrix:
        """The scatter-add of :meth:`FemModel.stiffness_action`'s element and spring forces
        onto the DOFs (:func:`_scatter`), made once."""
        return _scatter(_force_slots(self.links, self.spring_dofs), self.stiffness.shape[0])


#: Up to this many posture-free parts (:func:`_posture_free`) are kept, each of a model of at
#: most PATTERN_CACHE_MAX triplets (some 3500-4000 DOFs: 0.8 MB, and as much again for what
#: fem.spectrum derives from it, at the limit; 0.1 MB for the three-link arm at 22 el/link).
POSTURE_FREE_CACHE_SIZE = 16


@pure_cache(maxsize=POSTURE_FREE_CACHE_SIZE)
def _posture_free(
    links: tuple[Link, ...],
    joints: tuple[float | None, ...],
    counts: tuple[int, ...],
    theory: str,
    axial: str,
) -> PostureFree:
    """:func:`_posture_free_part`, a pure function of frozen inputs, cached
    (:func:`flexmodes.caching.pure_cache`): every posture of an arm (a posture map, a solve
    repeated) shares it."""
    return _posture_free_part(links, joints, counts, theory, axial, shared=True)


def _posture_free_part(
    links: tuple[Link, ...],
    joints: tuple[float | None, ...],
    counts: tuple[int, ...],
    theory: str,
    axial: str,
    *,
    shared: bool,
) -> PostureFree:
    """K, K_axial, M_local, the selection and the rigid fields of W, and the meshes of a chain
    of ``links`` with joints of stiffness ``joints`` (None rigid, 0 a pin): everything of the
    model but the frames, which alone depend on the joint angles; its arrays are read-only."""
    used = used_dofs(theory, axial)
    extensible = theory != "inextensible"
    node_slots = np.array([0, 1, 2] if extensible else [1, 2])
    bubbles = np.flatnonzero(used[6:]) + 6

    k_trip, kax_trip, m_trip = _Triplets(), _Triplets(), _Triplets()
    # W = selection + G F, each built row by row in CSR order (see _csr_rows)
    relative_of: list[np.ndarray] = []  # the relative DOF of each absolute one, or -1
    field_counts: list[np.ndarray] = []  # G: entries of each absolute DOF's row
    field_cols: list[np.ndarray] = []
    field_values: list[np.ndarray] = []
    meshes: list[LinkMesh] = []
    twists: list[int] = []
    spring_dofs: list[int] = []
    spring_k: list[float] = []
    pin_dofs: list[int] = []
    counter = 0  # relative DOFs so far
    absolute = 0  # absolute local DOFs so far
    for i, (link, stiffness) in enumerate(zip(links, joints, strict=True)):
        ne = counts[i]
        twists.append(-1 if stiffness is None else counter)
        if stiffness is not None:
            if stiffness > 0.0:
                spring_dofs.append(counter)
                spring_k.append(float(stiffness))
            else:
                pin_dofs.append(counter)
            counter += 1

        # Relative DOFs, element by element: its bubbles, then its second node.
        per_element = len(bubbles) + len(node_slots)
        base = counter + per_element * np.arange(ne)
        counter += per_element * ne
        nodes = np.full((ne + 1, 3), -1, dtype=int)  # relative (u, v, psi) of each node
        nodes[1:, node_slots] = (base + len(bubbles))[:, None] + np.arange(len(node_slots))
        dofs = np.full((ne, N_LOCAL), -1, dtype=int)
        dofs[:, list(_NODE_A)] = nodes[:-1]
        dofs[:, list(_NODE_B)] = nodes[1:]
        dofs[:, bubbles] = base[:, None] + np.arange(len(bubbles))
        # Absolute local DOFs (u, v, psi at every node, the first included; the bubbles).
        stride = 3 + len(bubbles)
        abs_nodes = absolute + stride * np.arange(ne + 1)[:, None] + np.arange(3)[None, :]
        abs_dofs = np.full((ne, N_LOCAL), -1, dtype=int)
        abs_dofs[:, list(_NODE_A)] = abs_nodes[:-1]
        abs_dofs[:, list(_NODE_B)] = abs_nodes[1:]
        abs_dofs[:, bubbles] = abs_nodes[:-1, :1] + 3 + np.arange(len(bubbles))[None, :]
        absolute += stride * ne + 3

        h = link.length / ne
        k_link, k_axial, m_link = _link_matrices(link, h, theory, axial)
        k_trip.add_shared(dofs, k_link)
        if extensible:
            kax_trip.add_shared(dofs, k_axial)
        m_trip.add_shared(abs_dofs, m_link)
        body = np.diag([link.tip_mass, link.tip_mass, link.tip_inertia])
        m_trip.add_block(abs_nodes[-1], abs_nodes[-1], body)
        for a in (dofs, nodes):
            a.flags.writeable = False
        meshes.append(
            LinkMesh(
                length=link.length,
                n_elements=ne,
                h=h,
                phi=float(shear_parameter(link, np.array(h), theory)),
                dofs=dofs,
                frame_dofs=np.zeros(0, dtype=int),
                frame=np.zeros((3, 0)),
                tip_dofs=nodes[-1],
                k_def=k_link[np.ix_(DEFORMATION_DOFS, DEFORMATION_DOFS)],
                k_def_axial=k_axial[np.ix_(DEFORMATION_DOFS, DEFORMATION_DOFS)],
            )
        )
        # W's rows of this link's absolute DOFs, in order: the relative DOF each one adds
        # (none at the first node), and the rigid field u = a, v = b + beta x, psi = beta of
        # every node (rows u, v, psi with 1, 2, 1 entries; a bubble's row has none).
        rel = np.full(stride * ne + 3, -1, dtype=int)
        start = abs_nodes[0, 0]
        rel[abs_nodes[1:, node_slots] - start] = nodes[1:, node_slots]
        rel[abs_dofs[:, bubbles] - start] = dofs[:, bubbles]
        relative_of.append(rel)
        per_row = np.zeros(stride * ne + 3, dtype=int)
        per_row[abs_nodes - start] = (1, 2, 1)
        field_counts.append(per_row)
        field_cols.append(np.broadcast_to(3 * i + np.array([0, 1, 2, 2]), (ne + 1, 4)).ravel())
        values = np.ones((ne + 1, 4))
        values[:, 2] = h * np.arange(ne + 1)
        field_values.append(values.ravel())

    for dof, k in zip(spring_dofs, spring_k, strict=True):
        k_trip.add_block(np.array([dof]), np.array([dof]), np.array([[k]]))
    n_frames = 3 * len(links)
    relative = np.concatenate(relative_of)
    has = relative >= 0
    out = PostureFree(
        stiffness=k_trip.matrix(counter),
        axial_stiffness=kax_trip.matrix(counter),
        local_mass=m_trip.matrix(absolute),
        selection=_csr_rows(
            np.ones(int(has.sum())), relative[has], has.astype(int), (absolute, counter)
        ),
        rigid_fields=_csr_rows(
            np.concatenate(field_values),
            np.concatenate(field_cols),
            np.concatenate(field_counts),
            (absolute, n_frames),
        ),
        links=tuple(meshes),
        twists=np.array(twists, dtype=int),
        spring_dofs=np.array(spring_dofs, dtype=int),
        spring_stiffness=np.array(spring_k, dtype=float),
        pin_dofs=np.array(pin_dofs, dtype=int),
        shared=shared,
    )
    for matrix in (out.stiffness, out.axial_stiffness, out.local_mass, out.selection):
        for a in (matrix.data, matrix.indices, matrix.indptr):
            a.flags.writeable = False
    for a in (out.rigid_fields.data, out.rigid_fields.indices, out.rigid_fields.indptr):
        a.flags.writeable = False
    for a in (out.twists, out.spring_dofs, out.spring_stiffness, out.pin_dofs):
        a.flags.writeable = False
    return out


@pure_cache(maxsize=256)
def _link_matrices(
    link: Link, h: float, theory: str, axial: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The element stiffness, its axial part and the element mass (10 x 10 each) of ``link``
    cut into elements of length ``h``; read-only arrays, computed once for each distinct
    (link, h, theory, axial) (:func:`flexmodes.caching.pure_cache`)."""
    em = element_matrices(link, np.array([h]), theory=theory, axial=axial)
    # Zero on the inextensible link's subspace anyway (no relative axial motion).
    extensible = theory != "inextensible"
    k_link = em.stiffness[0] if extensible else em.bending_stiffness[0]
    k_axial = em.axial_stiffness[0] if extensible else np.zeros_like(em.axial_stiffness[0])
    out = (k_link, k_axial, em.mass[0])
    for a in out:
        a.flags.writeable = False
    return out


def _csr_rows(
    data: np.ndarray, indices: np.ndarray, counts: np.ndarray, shape: tuple[int, int]
) -> sp.csr_matrix:
    """A CSR matrix from its entries in row order (column indices ascending within a row) and
    the number of entries of each row, without a COO pass."""
    indptr = np.zeros(len(counts) + 1, dtype=_INDEX)
    np.cumsum(counts, out=indptr[1:])
    out = sp.csr_matrix(
        (np.asarray(data, float), np.asarray(indices, _INDEX), indptr), shape=shape, copy=False
    )
    out.has_sorted_indices = True
    return out


def _next_angle(manipulator: Manipulator, i: int) -> float:
    """theta_{i+2}, the angle from link i+1's axis to the next link's (0 after the last), rad."""
    joints = manipulator.joints
    return joints[i + 1].angle if i + 1 < len(joints) else 0.0
