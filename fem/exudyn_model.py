"""The manipulator as an exudyn flexible multibody system, linearised about its posture.

This is the only module of flexmodes that imports exudyn. :func:`build` describes a
:class:`~flexmodes.model.Manipulator` as exudyn items (``ExudynModel.mbs`` assembles them into
one exudyn ``MainSystem``); :func:`linearise` has exudyn linearise them (mass matrix M,
stiffness matrix K and the constraint Jacobian C at the reference configuration);
:func:`eigen` solves the constrained eigenproblem in coordinates relative to each link's
rigid motion, and :func:`solve` adds the mode shapes and a statement of their accuracy.

Links
-----
``timoshenko``
    ``ObjectBeamGeometricallyExact2D`` (Simo-Reissner beam: axial, shear and bending strain,
    translational and rotary inertia) on three ``NodeRigidBody2D`` nodes per element (ends and
    mid-point), which makes the element quadratic in displacement and rotation.
``euler-bernoulli``
    ``ObjectANCFCable2D`` (absolute nodal coordinates: position and slope per node, cubic
    Hermite interpolation of the position; axial strain and curvature, no shear, no rotary
    inertia) on ``NodePoint2DSlope1`` nodes whose reference slope is the unit tangent.
``inextensible``
    Refused: neither exudyn element has axially rigid kinematics.

Joints and bodies
-----------------
Rigid ties are exact constraints (or a shared node), never penalty springs
(docs/FORMULATION.md (X.1) states the joints). A rigid joint of the Timoshenko model shares
the node of the two links (the element measures rotation relative to the reference, so one
node serves links at any angle); an elastic joint has a node on each
side, ties their translations and joins their rotation coordinates by an
``ObjectConnectorCoordinateSpringDamper`` of stiffness k_T (none for a pin). The
Euler-Bernoulli model ties translations the same way and holds a rigid joint by a constraint
on a ``MarkerBodiesRelativeRotationCoordinate`` (offset = the joint angle) between the two
cables' cross-sections; an elastic joint's spring acts between the rotation coordinates of two
rigid bodies, each tied to one cross-section in position and rotation (a spring on the
relative-rotation marker itself gets a numerically differentiated stiffness, about 1e-7 k_T
in error, which a stiff joint turns into frequency errors of 1e-4). The body M_i, J_i at the
distal end of link i is an ``ObjectRigidBody2D`` on the end node (Timoshenko) or on such a
tied rigid body (Euler-Bernoulli), so it stays on the side of link i. Gravity is off; no
load, no damping; exudyn writes no files and prints nothing.

Linearisation
-------------
exudyn's ``ComputeLinearizedSystem`` returns dense N x N matrices (and its solver keeps dense
copies), so one linearisation of the whole system needs several times 8 N^2 bytes: 200 links
at the old pre-solve's 16 elements a link (N = 19203) grew to 9.2 GB, where exudyn's
``GetSystemMassMatrix`` could not allocate its 2.9 GB result and pybind11 reported that as a
TypeError ("Unable to convert function return value to a Python type"). :func:`linearise`
therefore has exudyn linearise *pieces* of the model: runs of at most SEGMENT_ELEMENTS
consecutive elements of one link, and the items of the joints, JOINT_BATCH joints a piece
(ties, springs, bodies; a cable that a joint's rotation marker reads is copied in with no
mass and no stiffness). The elements of a run are alike (one section, orientation and
length), so exudyn linearises the first of them in a system of its own and its matrices are
scattered onto every element of the run (:func:`_alike_elements`; adding the items to an
exudyn system costs more than linearising them). Every exudyn item contributes to M, K and C
through its own coordinates only, so the pieces, scattered into sparse matrices by node, add
up to the linearisation of the whole system (tests/fem/test_exudyn_model.py checks this
against ``ComputeLinearizedSystem``: K to the rounding of the nodes' positions, which makes
each element's matrices differ from the first's by eps x / h), in memory linear in the
model's size; the stiffness of each link is kept apart.

Eigen solution
--------------
The constraints are satisfied exactly by the coordinates z the eigenproblem is solved in
(:func:`relative_coordinates`): for each link, the rotation psi_i of its joint when the joint
is elastic (relative to the end of link i - 1) or a pin (the link's own rotation, which the
pin frees), and its *elastic* coordinates, the motion of its nodes relative to the rigid
motion of its base cross-section. The absolute coordinates are q = B z, B sparse. Each link's
strain energy is then its exudyn stiffness acting on its elastic coordinates only
(K_i R_i = 0 for the rigid motions R_i of a stress-free link is used exactly, instead of
through the cancellation of large entries whose rounding, eps |K_i|, a stiff link's rigid
motion would multiply), and a joint spring acts on its psi_i alone. This is what keeps the
eigenproblem well conditioned when links differ in E I by 1e10, carry bodies through stiff,
light links, or hang on springs from 1e-6 to 1e18 N m/rad: in absolute coordinates such arms
were off by up to 990 % (the first 8 frequencies of a steel strip carrying a body on a link
1e10 times stiffer). The reduced stiffness K_z is block diagonal and positive definite except
for an exactly zero row and column per pin; those rigid-body modes are returned exactly
(0 Hz, one per pin: the mechanism's mobility) and the elastic ones solve K_z x = lambda S x
with S the mass matrix condensed on the pins' psi (a rank-n_pins update), by Lanczos on the
inverted pencil in standard form, Z^T S Z y = mu y with Z^T K_EE Z = I from K_EE's banded
Cholesky factor (``scipy.sparse.linalg.eigsh`` in the Euclidean inner product; the factor is
one of independent link blocks; where K_EE's band is wide, shift-invert Lanczos at sigma = 0
with SuperLU, in K's inner product where rounding left S indefinite) or, for small models, a
dense solve of the inverted pencil. The eigenvalues are the Rayleigh
quotients of the Lanczos vectors, and a Davidson step refines vectors whose backward error
is above 1e-12 (a very soft mode below stiff ones leaves eps lambda_k / lambda_1 in them).

Accuracy
--------
Both elements converge as h^4 in frequency (tests/fem/test_exudyn_closed_forms.py). Every
mode carries (:class:`~flexmodes.results.Accuracy`):

- its normwise backward error ||K_z z - lambda M_z z|| / ((||K_z|| + |lambda| ||M_z||) ||z||)
  (docs/FORMULATION.md (E.10))
  in 1-norms (vector 1-norms and the induced matrix norm, consistent) on the pencil solved, a
  few 1e-16 for a converged solve;
- an estimate of its relative frequency error: the same model on a second mesh (half the
  elements a link where the mesh resolves the highest mode as the default mesh does, twice
  them otherwise), paired by order and extrapolated at the order 4, plus NOISE_FACTOR times
  the rounding noise of exudyn's K entries (:class:`Modes`), which grows with the mesh on
  slender Timoshenko links (4e-6 at 512 elements a link of the two-link paper arm, L/h 833),
  and the rounding of the mass condensed on the pins (where a light link's own motion moves
  far heavier ones as a pin's rotation does, it is a small difference of large terms: above
  CANCELLATION_WARN every elastic mode is warned).

When an estimate exceeds what exudyn promises (PROMISED_RTOL, 1e-5; BACKWARD_ERROR_WARN for
the backward error), :func:`solve` warns with an :class:`~flexmodes.errors.AccuracyWarning`
naming the modes, the estimate and what to do; above the hard limits (REFUSE_RTOL,
BACKWARD_ERROR_REFUSE) it refuses with a :class:`~flexmodes.errors.SolverError`. A request
for more modes than the model has is an :class:`~flexmodes.errors.OptionError`.

Default mesh
------------
One fixed mesh cannot serve every case: the slender cantilever's tenth mode needs some 130
quadratic elements, a three-link arm's first ten modes a tenth of that. Without ``elements``,
:func:`solve` therefore meshes each link for the case (:func:`default_mesh`): a coarse
pre-solve (16 elements a link, more for many modes) gives the highest requested frequency
omega_m, and link i gets N_i = ceil(C k_i L_i) + 2 elements, k_i its largest wavenumber at
omega_m, within [MIN_ELEMENTS, MAX_ELEMENTS]. The factor C (MESH_FACTOR) holds the truncation
error of every requested mode near 4e-6, so that 10, 50 or 200 modes meet 1e-5. Where that
mesh would give the lowest modes more rounding noise than half the promise (slender
Timoshenko links asked for many modes), they come from a coarser mesh of their own: a band
(``details["bands"]``).

Memory
------
:func:`memory_estimate` gives the peak bytes of a request before anything is allocated (the
items and sparse matrices per element, the links' frames in B, the Lanczos basis and the
modes), from a predicted default mesh (:func:`predicted_mesh`). It grows as the square of the
modes asked (the mesh and the Lanczos basis both grow with them): 10 links, Euler-Bernoulli,
500 modes 0.58 GB measured (0.63 estimated), 2000 modes 7.6 GB estimated.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import exudyn as exu
import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from exudyn.itemInterface import (
    MarkerBodiesRelativeRotationCoordinate,
    MarkerNodeCoordinate,
    NodePoint2DSlope1,
    NodePointGround,
    NodeRigidBody2D,
    ObjectANCFCable2D,
    ObjectBeamGeometricallyExact2D,
    ObjectConnectorCoordinate,
    ObjectConnectorCoordinateSpringDamper,
    ObjectGround,
    ObjectRigidBody2D,
)

from fem.spectrum import ScaledCholesky, onenorm_estimate
from flexmodes.caching import pure_cache
from flexmodes.errors import AccuracyWarning, OptionError, SolverError
from flexmodes.formulas import largest_bending_wavenumber
from flexmodes.model import STATIONS_PER_LINK, Manipulator, check_modes, check_theory, stations
from flexmodes.results import Accuracy, ModalResult, make_result

SOLVER = "exudyn"

#: The default mesh (:func:`default_mesh`), calibrated so that the first 10 frequencies of
#: every bundled case (cases/*.toml), both theories, postures theta_2 .. theta_n = 0, 45 and
#: 90 deg and the three-link arm's (45, 90) and (90, -90), are within 1e-5 of the exact
#: solver's (tests/fem/test_exudyn_default_mesh.py; the study in
#: benchmarks/exudyn_vs_fem.py): N_i = clamp(ceil(C k_i L_i) + MESH_MARGIN, MIN_ELEMENTS,
#: MAX_ELEMENTS), k_i the largest wavenumber of link i at the highest requested frequency.
#:
#: C by theory. Both elements' frequency errors behave as c (k h)^4 for a mode whose largest
#: wavenumber in a link is k (h the element length): measured c = 2.1e-3 for the quadratic
#: geometrically exact beam and 7e-4 for the cubic cable, alike on the slender cantilever's
#: tenth mode and the two-link arm's. C = (c / 4e-6)^(1/4), rounded: a truncation error of
#: about 4e-6 leaves room below the target.
MESH_FACTOR: dict[str, float] = {"timoshenko": 4.8, "euler-bernoulli": 3.6}
#: Elements added to every link: keeps links that carry little motion from being meshed by a
#: handful of elements whose shapes (and c (k h)^4 behaviour) are not yet asymptotic.
MESH_MARGIN = 2
#: Bounds of the default mesh per link. Below 8 elements a link's mode shapes at its 21
#: stations would come from a few polynomial pieces. The upper bound keeps one link's model
#: within some 24,000 coordinates (Timoshenko), a few hundred MB with the Lanczos basis of a
#: few hundred modes (:func:`memory_estimate`); a mode that would need more is reported in
#: ``details["mesh_capped"]`` and by its error estimate.
MIN_ELEMENTS = 8
MAX_ELEMENTS = 4000
#: Elements a link of the coarse pre-solve that estimates the highest requested frequency
#: (at least ``modes / n_links``, so that many modes get a finer pre-solve; refined to
#: k L / PRESOLVE_RESOLUTION elements a link where a link's k L exceeds PRESOLVE_RESOLUTION
#: times its elements, at which the coarse frequency would be off by more than a few per cent).
PRESOLVE_ELEMENTS = 16
PRESOLVE_RESOLUTION = 2.0

#: What exudyn promises: every frequency within this relative error of the converged one,
#: at the default mesh (and checked at any mesh: a given mesh that does not reach it warns).
PROMISED_RTOL = 1e-5
#: Frequency convergence order of both elements (tests/fem/test_exudyn_closed_forms.py,
#: fitted slopes 3.87 to 4.05), at which the second mesh's difference is extrapolated.
ORDER = 4.0
#: Above this estimated relative frequency error the answer is refused: the frequency is not
#: known to within its own size (with the second mesh twice as fine, the two meshes'
#: frequencies differ by a factor of about 2 or more), a number no use can be made of; below
#: it a mesh study still learns the order of magnitude (validation's convergence studies run
#: exudyn from 2 elements a link).
REFUSE_RTOL = 1.0
#: The rounding noise of exudyn's stiffness entries (:class:`Modes`, independent roundings of
#: one ulp) underestimates the error it causes: exudyn forms entries from larger
#: intermediates. Measured (error / noise) up to 3.3 on the slender Timoshenko two-link arm
#: (L/h = 833) at 50 to 400 elements a link, where that error grows as N^1.5 and reaches
#: 6e-6 at 400; the estimate counts it NOISE_FACTOR times.
NOISE_FACTOR = 4.0
#: Above this relative rounding of the mass condensed on the pins (:class:`Modes`,
#: ``cancellation``; 1e-13 at most on the bundled arms, 8e-11 on a 6 t block hanging on a
#: 0.26 mm tube from a pin, whose frequencies are still right to 1e-8) every elastic mode is
#: warned: at 2e-2 (a 0.24 mm tube carrying 3 t from a pinned shoulder) modes whose own
#: estimate was 1e-8 came out 14 % off.
CANCELLATION_WARN = 1e-8
#: A converged eigen solve leaves backward errors of a few eps times sqrt(n) (measured at most
#: 1e-14 on the fuzzed arms); above BACKWARD_ERROR_WARN a pair is not a converged eigenpair of
#: the model, above BACKWARD_ERROR_REFUSE (sqrt(eps)) not one at all.
BACKWARD_ERROR_WARN = 1e-10
BACKWARD_ERROR_REFUSE = 1.5e-8

#: Elements of one link that make one run of :func:`linearise`. exudyn linearises the first
#: element of each run alone (:func:`_alike_elements`), so a run's length no longer sets the
#: memory, as it did when a run was linearised whole (64 quadratic elements, 387
#: coordinates: 1.2 MB a dense matrix; building the items cost 55 us an element, linearising
#: them 22 us).
SEGMENT_ELEMENTS = 64
#: The items of up to this many joints (ties, springs, bodies: at most 19 coordinates a
#: joint with its ghost cables) are linearised as one piece: one exudyn system instead of a
#: system a joint, whose set-up (0.3 ms) cost more than linearising the joint.
JOINT_BATCH = 16

#: Element names by theory, as reported in ``details``.
ELEMENT_TYPES: dict[str, str] = {
    "timoshenko": "ObjectBeamGeometricallyExact2D (3 nodes, quadratic)",
    "euler-bernoulli": "ObjectANCFCable2D (cubic Hermite)",
}

#: The relative coordinates satisfy the constraints exactly (a builder error would leave
#: residuals of order 1); exudyn's Jacobian of a cable's rotation constraint carries the
#: rounding of the Hermite slope at the element's end, some 70 eps / h on the position
#: coordinates against 1 on the slopes, which B's lever arms (up to the arm's length L)
#: multiply (measured |C B| = 1.5e-12 at h = 1 mm, L = 0.1 m). Accepted:
#: |C B| <= this times eps (L / h_min) |C|.
_CONSTRAINT_TOL = 256.0
#: Reduced problems up to this size are solved dense (eigh of the inverted pencil, about 10 ms
#: at 300); larger ones by shift-invert Lanczos.
_DENSE_SIZE = 60
#: K_EE's banded Cholesky factor serves the Lanczos solve up to this bandwidth (a link's
#: coordinates in turn: 7 for Euler-Bernoulli, 8 for Timoshenko); a wider band (never seen)
#: is factorised by SuperLU.
_BAND_LIMIT = 64
#: A Davidson correction of unit M-norm adds a direction to the basis if more than this of
#: its squared norm is outside the modes' span (below it, rounding would only add noise).
_NEW_DIRECTION = 1e-10
#: Seed of the Lanczos start vector: the same request gives the same bits.
_LANCZOS_SEED = 20240601

#: The kinds of exudyn items.
_KINDS = ("node", "marker", "object")
#: ODE2 coordinates per node type and algebraic equations per object type.
_NODE_COORDINATES: dict[type, int] = {NodeRigidBody2D: 3, NodePoint2DSlope1: 4, NodePointGround: 0}
_OBJECT_EQUATIONS: dict[type, int] = {ObjectConnectorCoordinate: 1}
#: The item fields that refer to other items, by item type: (field, kind of the item).
_REFERENCES: dict[type, tuple[tuple[str, str], ...]] = {
    MarkerNodeCoordinate: (("nodeNumber", "node"),),
    MarkerBodiesRelativeRotationCoordinate: (("bodyNumbers", "object"),),
    ObjectBeamGeometricallyExact2D: (("nodeNumbers", "node"),),
    ObjectANCFCable2D: (("nodeNumbers", "node"),),
    ObjectRigidBody2D: (("nodeNumber", "node"),),
    ObjectConnectorCoordinate: (("markerNumbers", "marker"),),
    ObjectConnectorCoordinateSpringDamper: (("markerNumbers", "marker"),),
}
#: Fields set to zero in a *ghost*: a body a piece needs only for a marker to read it.
_INERT_FIELDS = (
    "massPerLength",
    "crossSectionInertia",
    "bendingStiffness",
    "axialStiffness",
    "shearStiffness",
    "mass",
    "inertia",
)


# --------------------------------------------------------------------------------------------
# The items of a model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Items:
    """The exudyn items of one model, in the order they were added.

    exudyn numbers nodes, markers and objects by kind in that order, so item ``k`` of a kind
    is number ``k`` in the assembled system, and every reference points to an earlier item.

    Attributes
    ----------
    nodes, markers, objects : tuple
        exudyn item-interface objects (``NodeRigidBody2D(...)`` etc.).
    order : tuple of (str, int)
        ``("node" | "marker" | "object", number)`` in the order of addition.
    groups : tuple of (str, int)
        For each object, ``("link", i)`` for the elements of link i (0-based),
        ``("joint", i)`` for the ties, springs and bodies at joint i (i = n for the body at
        the free end), ``("ground", 0)`` for the ground.
    """

    nodes: tuple
    markers: tuple
    objects: tuple
    order: tuple[tuple[str, int], ...]
    groups: tuple[tuple[str, int], ...]

    def references(self, kind: str, number: int) -> dict[str, list[int]]:
        """The items one item refers to, by kind: ``{"node": [...], "marker": [...], ...}``."""
        item = self._of(kind)[number]
        out: dict[str, list[int]] = {"node": [], "marker": [], "object": []}
        for name, target in _REFERENCES.get(type(item), ()):
            value = getattr(item, name)
            out[target] += [int(v) for v in value] if isinstance(value, list) else [int(value)]
        return out

    def _of(self, kind: str) -> tuple:
        return {"node": self.nodes, "marker": self.markers, "object": self.objects}[kind]

    @functools.cached_property
    def positions(self) -> dict[str, np.ndarray]:
        """Position in :attr:`order` of each item, by kind."""
        out = {kind: np.zeros(len(self._of(kind)), dtype=int) for kind in _KINDS}
        for place, (kind, number) in enumerate(self.order):
            out[kind][number] = place
        return out

    @functools.cached_property
    def node_coordinates(self) -> np.ndarray:
        """ODE2 index of each node's first coordinate (-1 for the ground), shape (n_nodes,)."""
        sizes = np.array([_NODE_COORDINATES[type(n)] for n in self.nodes], dtype=int)
        start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        return np.where(sizes > 0, start, -1)

    @functools.cached_property
    def n_coordinates(self) -> int:
        """Number of ODE2 coordinates."""
        return int(sum(_NODE_COORDINATES[type(n)] for n in self.nodes))

    @functools.cached_property
    def object_equations(self) -> np.ndarray:
        """Index of each object's algebraic equation (-1 for none), shape (n_objects,)."""
        sizes = np.array([_OBJECT_EQUATIONS.get(type(o), 0) for o in self.objects], dtype=int)
        start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        return np.where(sizes > 0, start, -1)

    @functools.cached_property
    def n_constraints(self) -> int:
        """Number of algebraic equations (all holonomic, linear at the reference)."""
        return int(sum(_OBJECT_EQUATIONS.get(type(o), 0) for o in self.objects))


class _Recorder:
    """Stands in for ``exudyn.MainSystem`` while a model is built: keeps the items and the
    group each object belongs to, and numbers them as exudyn would."""

    def __init__(self) -> None:
        self.nodes: list = []
        self.markers: list = []
        self.objects: list = []
        self.order: list[tuple[str, int]] = []
        self.groups: list[tuple[str, int]] = []
        self.group: tuple[str, int] = ("ground", 0)

    def _add(self, kind: str, store: list, item: object) -> int:
        store.append(item)
        self.order.append((kind, len(store) - 1))
        return len(store) - 1

    def AddNode(self, item: object) -> int:
        return self._add("node", self.nodes, item)

    def AddMarker(self, item: object) -> int:
        return self._add("marker", self.markers, item)

    def AddObject(self, item: object) -> int:
        self.groups.append(self.group)
        return self._add("object", self.objects, item)

    def GetObjectParameter(self, number: int, name: str) -> object:
        return getattr(self.objects[number], name)

    def items(self) -> Items:
        return Items(
            nodes=tuple(self.nodes),
            markers=tuple(self.markers),
            objects=tuple(self.objects),
            order=tuple(self.order),
            groups=tuple(self.groups),
        )


@dataclass(frozen=True)
class _Piece:
    """An assembled exudyn system holding some of a model's items."""

    system_container: exu.SystemContainer
    mbs: exu.MainSystem
    nodes: dict[int, int]
    objects: dict[int, int]


def _instantiate(items: Items, objects: Iterable[int] | None = None) -> _Piece:
    """An exudyn system of ``objects`` (all items for None), with what they refer to.

    The nodes and markers the objects refer to come along; a body that only a marker refers
    to comes as a *ghost*, with zero mass and stiffness, so that a piece's mass and stiffness
    are those of ``objects`` alone.
    """
    if objects is None:
        keep = {"node": set(range(len(items.nodes))), "marker": set(range(len(items.markers)))}
        keep["object"] = set(range(len(items.objects)))
        ghosts: set[int] = set()
    else:
        chosen = set(objects)
        keep = {"node": set(), "marker": set(), "object": set(chosen)}
        for o in chosen:
            for kind, numbers in items.references("object", o).items():
                keep[kind].update(numbers)
        ghosts = set()
        for m in keep["marker"]:
            refs = items.references("marker", m)
            keep["node"].update(refs["node"])
            ghosts.update(set(refs["object"]) - chosen)
        for o in ghosts:
            keep["object"].add(o)
            keep["node"].update(items.references("object", o)["node"])
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    local: dict[str, dict[int, int]] = {"node": {}, "marker": {}, "object": {}}
    add = {"node": mbs.AddNode, "marker": mbs.AddMarker, "object": mbs.AddObject}
    if objects is None:
        chosen_order = items.order
    else:  # in the order of addition, so that every reference points to an earlier item
        position = items.positions
        chosen_order = sorted(
            ((kind, n) for kind, numbers in keep.items() for n in numbers),
            key=lambda key: position[key[0]][key[1]],
        )
    for kind, number in chosen_order:
        item = items._of(kind)[number]
        fields = _REFERENCES.get(type(item), ())
        if objects is not None and (fields or (kind == "object" and number in ghosts)):
            item = copy.copy(item)
            for name, target in fields:
                value = getattr(item, name)
                mapped = local[target]
                setattr(
                    item,
                    name,
                    [mapped[int(v)] for v in value]
                    if isinstance(value, list)
                    else mapped[int(value)],
                )
            if kind == "object" and number in ghosts:
                for name in _INERT_FIELDS:
                    if hasattr(item, name):
                        setattr(item, name, 0.0)
        local[kind][number] = int(add[kind](item))
    try:
        mbs.Assemble()
    except (RuntimeError, ValueError) as exc:  # exudyn's own checks of items and parameters
        raise SolverError(SOLVER, f"exudyn refused the model: {exc}") from None
    return _Piece(system_container=sc, mbs=mbs, nodes=local["node"], objects=local["object"])


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ExudynModel:
    """An exudyn model of a manipulator and the maps needed to read its coordinates.

    Attributes
    ----------
    manipulator : Manipulator
    theory : str
        ``"timoshenko"`` or ``"euler-bernoulli"``.
    elements : tuple of int
        Elements of each link, shape (n_links,).
    element_type : str
    items : Items
        The exudyn items; :attr:`mbs` assembles them into one system.
    n_coordinates : int
        Number of ODE2 coordinates.
    n_constraints : int
        Number of algebraic equations (all holonomic, linear at the reference).
    link_nodes : tuple of ndarray of int
        For each link, the ODE2 index of the first coordinate of each of its beam nodes, in
        order along the link, shape (nodes_per_link,).
    link_elements : tuple of ndarray of int
        For each link, the exudyn object numbers of its beam elements, in order.
    link_node_x : tuple of ndarray
        Local abscissa of those nodes, m.
    joint_bodies : ndarray of int, shape (b, 3)
        Euler-Bernoulli: the rigid bodies tied to a cable's cross-section, one row each:
        ODE2 index of the body's node, the 0-based link, and 0 (tied at the link's start)
        or 1 (at its end). Empty for Timoshenko, whose bodies sit on beam nodes.
    translation_indices : ndarray of int, shape (N, 2)
        ODE2 indices of the global x and y displacement of every node that has coordinates
        (beam nodes and joint-body nodes): a rigid translation moves exactly these.
    station_u, station_v : scipy.sparse.csr_matrix, shape (n * STATIONS_PER_LINK, n_coordinates)
        Local axial (U) and transverse (V) displacement at the common stations, interpolated
        with each element's own shape functions, as linear maps of the coordinates (made on
        first use).
    """

    manipulator: Manipulator
    theory: str
    elements: tuple[int, ...]
    element_type: str
    items: Items
    n_coordinates: int
    n_constraints: int
    link_nodes: tuple[np.ndarray, ...]
    link_elements: tuple[np.ndarray, ...]
    link_node_x: tuple[np.ndarray, ...]
    joint_bodies: np.ndarray
    translation_indices: np.ndarray

    @functools.cached_property
    def _station_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        # made on first use: a second mesh of an error estimate needs no shapes
        return _station_maps(self.manipulator, self.theory, self.link_nodes, self.n_coordinates)

    @property
    def station_u(self) -> sp.csr_matrix:
        """The map to U at the stations (see the class attributes)."""
        return self._station_matrices[0]

    @property
    def station_v(self) -> sp.csr_matrix:
        """The map to V at the stations (see the class attributes)."""
        return self._station_matrices[1]

    @functools.cached_property
    def _assembled(self) -> _Piece:
        return _instantiate(self.items)

    @property
    def mbs(self) -> exu.MainSystem:
        """The whole model as one assembled exudyn system (built on first use; the solve
        itself works on pieces, :func:`linearise`)."""
        return self._assembled.mbs

    @property
    def system_container(self) -> exu.SystemContainer:
        """The container that keeps :attr:`mbs` alive."""
        return self._assembled.system_container


@dataclass(frozen=True, eq=False)
class LinearisedSystem:
    """The linearised model: M q'' + K q = C lambda, C^T q = 0.

    Attributes
    ----------
    mass, stiffness : scipy.sparse.csr_matrix, shape (N, N)
        Symmetric, in the model's ODE2 coordinates (kg, N/m and their rotational kin);
        ``stiffness`` is the sum of the links' and the joints'.
    constraints : scipy.sparse.csr_matrix, shape (n_constraints, N)
        The constraint Jacobian, one row per algebraic equation.
    link_stiffness : tuple of scipy.sparse.csr_matrix, shape (N, N)
        The stiffness of each link's elements alone.
    joint_stiffness : scipy.sparse.csr_matrix, shape (N, N)
        The stiffness of the joint springs alone.
    """

    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    constraints: sp.csr_matrix
    link_stiffness: tuple[sp.csr_matrix, ...]
    joint_stiffness: sp.csr_matrix


# --------------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Parts:
    """Stiffness switches: the full model, or the one that keeps only the axial stiffness."""

    bending: bool = True
    shear: bool = True
    axial: bool = True
    joints: bool = True


_FULL = _Parts()
#: The whole axial-only model: the reference of the one-element-a-link axial stiffness
#: (:func:`_axial_link_stiffness`) in tests/fem/test_exudyn_model.py.
_AXIAL_ONLY = _Parts(bending=False, shear=False, axial=True, joints=False)


def _is_count(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 1


def _link_elements(elements: int | Sequence[int], n_links: int) -> tuple[int, ...]:
    """``elements`` as one count per link: an integer for every link, or one per link."""
    if _is_count(elements):
        return (int(elements),) * n_links
    if (
        isinstance(elements, Sequence)
        and not isinstance(elements, str)
        and len(elements) == n_links
        and all(_is_count(e) for e in elements)
    ):
        return tuple(int(e) for e in elements)
    raise OptionError(
        "elements",
        repr(elements),
        f"an integer >= 1 (elements on every link) or a sequence of {n_links} such integers "
        "(one per link)",
    )


def _check_theory(theory: str) -> None:
    check_theory(theory)
    if theory == "inextensible":
        raise SolverError(
            SOLVER,
            "the inextensible theory has no exudyn model (neither the geometrically exact "
            "beam nor the ANCF cable is axially rigid); use --theory timoshenko or "
            "euler-bernoulli, or another solver",
        )


def build(
    manipulator: Manipulator, *, theory: str = "timoshenko", elements: int | Sequence[int]
) -> ExudynModel:
    """The exudyn model of ``manipulator`` in its posture.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli"}
    elements : int or sequence of int
        Elements on every link (an integer), or on each link (``n_links`` integers), >= 1.
        :func:`default_mesh` gives the one :func:`solve` uses when it is not given.

    Returns
    -------
    ExudynModel

    Raises
    ------
    SolverError
        For ``theory="inextensible"``, or a Timoshenko link without a shear coefficient.
    ValueError
        For an unknown theory; an :class:`~flexmodes.errors.OptionError` (a ValueError) for
        a bad ``elements``.
    """
    return _build(manipulator, theory=theory, elements=elements, parts=_FULL)


class _Builder:
    """Adds the items of one model to a recorder and keeps the bookkeeping (for _build)."""

    def __init__(self, mbs: _Recorder, manipulator: Manipulator, parts: _Parts) -> None:
        self.mbs = mbs
        self.manipulator = manipulator
        self.parts = parts
        self.ground_node = mbs.AddNode(NodePointGround())
        self.ground_marker = mbs.AddMarker(
            MarkerNodeCoordinate(nodeNumber=self.ground_node, coordinate=0)
        )
        self.ground_object = mbs.AddObject(ObjectGround())
        # computed once: the manipulator derives them from its joints on every access
        self.phi = manipulator.absolute_angles
        self.origins = manipulator.joint_positions
        self.moving_nodes: list[int] = []
        self.link_nodes: list[list[int]] = []
        self.link_elements: list[list[int]] = []
        self.link_x: list[np.ndarray] = []
        # (node, link, 0 at the link's start / 1 at its end) of the cables' joint bodies
        self.joint_bodies: list[tuple[int, int, int]] = []

    def at_link(self, index: int) -> None:
        """Objects added from here on are the elements of link ``index`` (0-based)."""
        self.mbs.group = ("link", index)

    def at_joint(self, index: int) -> None:
        """Objects added from here on belong to joint ``index`` (0-based; n: the free end)."""
        self.mbs.group = ("joint", index)

    def node(self, item: NodeRigidBody2D | NodePoint2DSlope1) -> int:
        n = self.mbs.AddNode(item)
        self.moving_nodes.append(n)
        return n

    def coordinate_marker(self, node: int, coordinate: int) -> int:
        return self.mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))

    def tie(self, node_b: int, coordinate_b: int, node_a: int | None, coordinate_a: int) -> None:
        """q_b = q_a (q_b = 0 for ``node_a`` None), an exact constraint:
        docs/FORMULATION.md (X.1)."""
        mb = self.coordinate_marker(node_b, coordinate_b)
        ma = self.ground_marker if node_a is None else self.coordinate_marker(node_a, coordinate_a)
        self.mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[mb, ma]))

    def spring(self, marker_a: int, marker_b: int, stiffness: float) -> None:
        """A torsional spring k (q_b - q_a)^2 / 2 between two coordinate markers:
        docs/FORMULATION.md (X.1)."""
        self.mbs.AddObject(
            ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[marker_a, marker_b], stiffness=stiffness, damping=0.0
            )
        )

    def hold(self, marker: int) -> None:
        """Hold a relative-rotation marker at zero, an exact constraint."""
        self.mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[marker, self.ground_marker]))

    def joint_stiffness(self, index: int) -> float | None:
        """k_T of joint ``index`` (0-based), None for rigid; 0 when springs are switched off."""
        k = self.manipulator.joints[index].stiffness
        if k is None:
            return None
        return float(k) if self.parts.joints else 0.0

    def relative_rotation(self, body_0: int, x_0: float, body_1: int, offset: float) -> int:
        """Marker measuring rotation(body_1 at 0) - rotation(body_0 at x_0) - offset."""
        return self.mbs.AddMarker(
            MarkerBodiesRelativeRotationCoordinate(
                bodyNumbers=[body_0, body_1],
                localPosition0=[x_0, 0.0, 0.0],
                localPosition1=[0.0, 0.0, 0.0],
                axis0=[0.0, 0.0, 1.0],
                offset=offset,
            )
        )


def _node_points(b: _Builder, index: int, per_link: int) -> np.ndarray:
    """Reference positions of ``per_link`` equally spaced nodes on link ``index``, m."""
    phi = float(b.phi[index])
    x = np.linspace(0.0, b.manipulator.links[index].length, per_link)
    return b.origins[index] + x[:, None] * np.array([math.cos(phi), math.sin(phi)])


def _lengths(points: np.ndarray, step: int) -> np.ndarray:
    """Element lengths as the distances of the stored end nodes.

    Not L / elements: a mismatch of rounding size (about eps x / h) is an axial prestrain
    whose geometric stiffness shows in the rigid-like first modes of slender arms.
    """
    return np.hypot(*(points[step::step] - points[:-step:step]).T)


def _build_timoshenko(b: _Builder, elements: tuple[int, ...]) -> None:
    manipulator, parts = b.manipulator, b.parts
    end_node: int | None = None
    end_point = np.zeros(2)
    for i, link in enumerate(manipulator.links):
        phi = float(b.phi[i])
        points = _node_points(b, i, 2 * elements[i] + 1)
        shared = i > 0 and manipulator.joints[i].is_rigid
        if shared:
            points[0] = end_point
        nodes = [
            end_node
            if j == 0 and shared
            else b.node(NodeRigidBody2D(referenceCoordinates=[p[0], p[1], phi]))
            for j, p in enumerate(points)
        ]
        first, k_joint = nodes[0], b.joint_stiffness(i)
        b.at_joint(i)
        if i == 0:
            b.tie(first, 0, None, 0)
            b.tie(first, 1, None, 1)
            if k_joint is None:
                b.tie(first, 2, None, 2)
            elif k_joint > 0.0:
                b.spring(b.ground_marker, b.coordinate_marker(first, 2), k_joint)
        elif not shared:
            b.tie(first, 0, end_node, 0)
            b.tie(first, 1, end_node, 1)
            if k_joint is not None and k_joint > 0.0:
                b.spring(b.coordinate_marker(end_node, 2), b.coordinate_marker(first, 2), k_joint)
        b.at_link(i)
        beams = [
            b.mbs.AddObject(
                ObjectBeamGeometricallyExact2D(
                    nodeNumbers=nodes[2 * e : 2 * e + 3],
                    length=float(h),
                    massPerLength=link.rhoS,
                    crossSectionInertia=link.rhoI,
                    bendingStiffness=link.EI if parts.bending else 0.0,
                    axialStiffness=link.ES if parts.axial else 0.0,
                    shearStiffness=link.kGS if parts.shear else 0.0,
                    includeReferenceRotations=False,
                )
            )
            for e, h in enumerate(_lengths(points, 2))
        ]
        if link.tip_mass > 0.0 or link.tip_inertia > 0.0:
            b.at_joint(i + 1)
            b.mbs.AddObject(
                ObjectRigidBody2D(
                    nodeNumber=nodes[-1], mass=link.tip_mass, inertia=link.tip_inertia
                )
            )
        end_node, end_point = nodes[-1], points[-1]
        b.link_nodes.append(nodes)
        b.link_elements.append(beams)
        b.link_x.append(np.linspace(0.0, link.length, 2 * elements[i] + 1))


def _joint_body(
    b: _Builder, link: int, at_end: bool, point: np.ndarray, cable: int, mass: float, inertia: float
) -> int:
    """A rigid body (``NodeRigidBody2D`` + ``ObjectRigidBody2D``) tied to a cable's
    cross-section (its start, or its end) in position and rotation (3 exact constraints);
    returns its node. Carries a joint body, or is massless and only hands the cross-section's
    rotation to a spring as a plain coordinate."""
    phi = float(b.phi[link])
    node = b.node(NodeRigidBody2D(referenceCoordinates=[point[0], point[1], phi]))
    body = b.mbs.AddObject(ObjectRigidBody2D(nodeNumber=node, mass=mass, inertia=inertia))
    cable_nodes = b.mbs.GetObjectParameter(cable, "nodeNumbers")
    cable_node = int(cable_nodes[1] if at_end else cable_nodes[0])
    x = float(b.mbs.GetObjectParameter(cable, "length")) if at_end else 0.0
    b.tie(node, 0, cable_node, 0)
    b.tie(node, 1, cable_node, 1)
    b.hold(b.relative_rotation(cable, x, body, 0.0))
    b.joint_bodies.append((node, link, int(at_end)))
    return node


def _build_ancf(b: _Builder, elements: tuple[int, ...]) -> None:
    """Cables with rigid joints held by a constraint on the relative rotation of the two
    cross-sections; an elastic joint's spring acts between the rotation coordinates of two
    rigid bodies tied to the cross-sections (a spring on the relative-rotation marker itself
    would get a numerically differentiated stiffness, 1e-7 k in error, which a stiff joint
    turns into frequency errors of 1e-4)."""
    manipulator, parts = b.manipulator, b.parts
    n = manipulator.n_links
    end_body: int | None = None
    for i, link in enumerate(manipulator.links):
        phi = float(b.phi[i])
        c, s = math.cos(phi), math.sin(phi)
        points = _node_points(b, i, elements[i] + 1)
        # the reference slope is the unit tangent: any other length is an axial prestrain
        nodes = [b.node(NodePoint2DSlope1(referenceCoordinates=[p[0], p[1], c, s])) for p in points]
        lengths = _lengths(points, 1)
        b.at_link(i)
        cables = [
            b.mbs.AddObject(
                ObjectANCFCable2D(
                    nodeNumbers=[nodes[e], nodes[e + 1]],
                    length=float(h),
                    massPerLength=link.rhoS,
                    bendingStiffness=link.EI if parts.bending else 0.0,
                    axialStiffness=link.ES if parts.axial else 0.0,
                )
            )
            for e, h in enumerate(lengths)
        ]
        first = nodes[0]
        k_joint = b.joint_stiffness(i)
        b.at_joint(i)
        if i == 0:
            b.tie(first, 0, None, 0)
            b.tie(first, 1, None, 1)
        else:
            b.tie(first, 0, b.link_nodes[-1][-1], 0)
            b.tie(first, 1, b.link_nodes[-1][-1], 1)
        if k_joint is None:
            if i == 0:
                marker = b.relative_rotation(b.ground_object, 0.0, cables[0], phi)
            else:
                end_cable = b.link_elements[-1][-1]
                end_x = float(b.mbs.GetObjectParameter(end_cable, "length"))
                marker = b.relative_rotation(
                    end_cable, end_x, cables[0], manipulator.joints[i].angle
                )
            b.hold(marker)
        else:
            start_body = _joint_body(b, i, False, points[0], cables[0], 0.0, 0.0)
            if k_joint > 0.0:
                before = b.ground_marker if i == 0 else b.coordinate_marker(end_body, 2)
                b.spring(before, b.coordinate_marker(start_body, 2), k_joint)
        # the body at the end of this link, on this link's side of the next joint; massless
        # when only the next joint's spring needs the end cross-section's rotation
        next_elastic = i + 1 < n and not manipulator.joints[i + 1].is_rigid
        end_body = None
        if link.tip_mass > 0.0 or link.tip_inertia > 0.0 or next_elastic:
            b.at_joint(i + 1)
            end_body = _joint_body(
                b, i, True, points[-1], cables[-1], link.tip_mass, link.tip_inertia
            )
        b.link_nodes.append(nodes)
        b.link_elements.append(cables)
        b.link_x.append(np.linspace(0.0, link.length, elements[i] + 1))


def _build(
    manipulator: Manipulator, *, theory: str, elements: int | Sequence[int], parts: _Parts
) -> ExudynModel:
    _check_theory(theory)
    elements = _link_elements(elements, manipulator.n_links)
    if theory == "timoshenko":
        for i, link in enumerate(manipulator.links, start=1):
            if not link.has_shear_coefficient:
                raise SolverError(
                    SOLVER,
                    f"link {i} has a custom section without a shear coefficient, which the "
                    "Timoshenko theory needs (give shear_coefficient in the section or link)",
                )
    recorder = _Recorder()
    b = _Builder(recorder, manipulator, parts)
    (_build_timoshenko if theory == "timoshenko" else _build_ancf)(b, elements)
    items = recorder.items()
    ode2 = items.node_coordinates
    n_coordinates = items.n_coordinates
    link_index = tuple(np.array([ode2[n] for n in nodes], dtype=int) for nodes in b.link_nodes)
    bodies = np.array(
        [[ode2[node], link, end] for node, link, end in b.joint_bodies], dtype=int
    ).reshape(-1, 3)
    return ExudynModel(
        manipulator=manipulator,
        theory=theory,
        elements=elements,
        element_type=ELEMENT_TYPES[theory],
        items=items,
        n_coordinates=n_coordinates,
        n_constraints=items.n_constraints,
        link_nodes=link_index,
        link_elements=tuple(np.array(e, dtype=int) for e in b.link_elements),
        link_node_x=tuple(b.link_x),
        joint_bodies=bodies,
        translation_indices=np.array([[ode2[n], ode2[n] + 1] for n in b.moving_nodes]),
    )


# --------------------------------------------------------------------------------------------
# Mode shapes at the stations
# --------------------------------------------------------------------------------------------


def _station_maps(
    manipulator: Manipulator, theory: str, link_index: tuple[np.ndarray, ...], n_coordinates: int
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Sparse maps from the coordinates to local U and V at the common stations.

    GE2D nodes carry (ux, uy, rotation) and the 3-node element interpolates the displacement
    with quadratic Lagrange polynomials through its end and mid nodes; ANCF nodes carry
    (ux, uy, slope_x, slope_y) and the cable interpolates the position with cubic Hermite
    polynomials in nodal position and slope (slope times element length h).
    """
    st = stations(manipulator)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    w_u: list[np.ndarray] = []
    w_v: list[np.ndarray] = []
    for i, (link, nodes) in enumerate(zip(manipulator.links, link_index, strict=True)):
        n_el = (len(nodes) - 1) // 2 if theory == "timoshenko" else len(nodes) - 1
        h = link.length / n_el
        xs = st.x[i]
        e = np.minimum((xs / h).astype(int), n_el - 1)
        xi = xs / h - e  # in [0, 1]
        if theory == "timoshenko":
            base = nodes[np.stack([2 * e, 2 * e + 1, 2 * e + 2], axis=1)]  # (21, 3)
            shape = np.stack(
                [2.0 * (xi - 0.5) * (xi - 1.0), -4.0 * xi * (xi - 1.0), 2.0 * xi * (xi - 0.5)],
                axis=1,
            )
            # global ux, uy of each node are its first two coordinates
            col_x, col_y, wt = base, base + 1, shape
        else:
            start, end = nodes[e], nodes[e + 1]
            h1 = 1.0 - 3.0 * xi**2 + 2.0 * xi**3
            h2 = h * (xi - 2.0 * xi**2 + xi**3)
            h3 = 3.0 * xi**2 - 2.0 * xi**3
            h4 = h * (xi**3 - xi**2)
            # position coordinates at 0, 1; slope coordinates at 2, 3 of each node
            col_x = np.stack([start, start + 2, end, end + 2], axis=1)
            col_y = col_x + 1
            wt = np.stack([h1, h2, h3, h4], axis=1)
        phi = float(st.absolute_angles[i])
        c, s = math.cos(phi), math.sin(phi)
        r = np.broadcast_to((i * STATIONS_PER_LINK + np.arange(len(xs)))[:, None], wt.shape)
        # U = c ux + s uy, V = -s ux + c uy
        rows += [r.ravel(), r.ravel()]
        cols += [col_x.ravel(), col_y.ravel()]
        w_u += [c * wt.ravel(), s * wt.ravel()]
        w_v += [-s * wt.ravel(), c * wt.ravel()]
    shape_out = (manipulator.n_links * STATIONS_PER_LINK, n_coordinates)
    r_all, c_all = np.concatenate(rows), np.concatenate(cols)
    su = sp.csr_matrix((np.concatenate(w_u), (r_all, c_all)), shape=shape_out)
    sv = sp.csr_matrix((np.concatenate(w_v), (r_all, c_all)), shape=shape_out)
    return su, sv


def element_displacement(
    model: ExudynModel, coordinates: np.ndarray, link: int, x: np.ndarray
) -> np.ndarray:
    """Global displacement at points of a link as exudyn's own elements interpolate it.

    A check of :attr:`ExudynModel.station_u` and ``station_v`` against exudyn (one exudyn
    call per point; not for production use). Sets the model's current coordinates.

    Parameters
    ----------
    model : ExudynModel
    coordinates : ndarray, shape (n_coordinates,)
        ODE2 coordinates (displacements from the reference).
    link : int
        1-based link number.
    x : ndarray, shape (p,)
        Local abscissae on the link, m, in [0, L].

    Returns
    -------
    ndarray, shape (p, 2)
        Global (x, y) displacement, m.
    """
    beams = model.link_elements[link - 1]
    length = model.manipulator.links[link - 1].length
    n_el = len(beams)
    x = np.asarray(x, dtype=float)
    e = np.minimum((x / (length / n_el)).astype(int), n_el - 1)
    local = x - e * (length / n_el)
    # the geometrically exact beam measures x from its mid-point, the cable from its start
    offset = 0.5 * length / n_el if model.theory == "timoshenko" else 0.0
    model.mbs.systemData.SetODE2Coordinates(
        np.asarray(coordinates, dtype=float), configuration=exu.ConfigurationType.Current
    )
    out = [
        model.mbs.GetObjectOutputBody(
            int(beams[k]),
            exu.OutputVariableType.Displacement,
            localPosition=[float(xl - offset), 0.0, 0.0],
            configuration=exu.ConfigurationType.Current,
        )[:2]
        for k, xl in zip(e, local, strict=True)
    ]
    return np.array(out, dtype=float)


# --------------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------------


def simulation_settings() -> exu.SimulationSettings:
    """Simulation settings under which exudyn writes no file and prints nothing.

    Pass them to any exudyn solver run on an :class:`ExudynModel` (exudyn's defaults write a
    ``solution/`` folder).

    The sparse linear-solver type only keeps exudyn from warning that a dense solver is slow
    for large models; the linearised matrices it returns are the same.
    """
    settings = exu.SimulationSettings()
    settings.solution.file.write = False
    settings.solution.restart.write = False
    settings.solution.sensors.active = False
    settings.staticSolver.verboseMode = 0
    settings.staticSolver.verboseModeFile = 0
    settings.show.computationTime = False
    settings.show.statistics = False
    settings.show.globalTimers = False
    settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    return settings


def _pieces(items: Items, *, joints: bool = True) -> list[tuple[tuple[str, int], list[int]]]:
    """The objects exudyn linearises together: runs of at most SEGMENT_ELEMENTS elements of
    one link, and (``joints``) the items of up to JOINT_BATCH joints; each with its group (a
    batch of joints: that of its last joint)."""
    by_group: dict[tuple[str, int], list[int]] = {}
    for number, group in enumerate(items.groups):
        by_group.setdefault(group, []).append(number)
    out = []
    batch: list[int] = []  # the objects of up to JOINT_BATCH joints, linearised together
    batched = 0
    for group, objects in by_group.items():
        if group[0] == "link":
            out += [
                (group, objects[k : k + SEGMENT_ELEMENTS])
                for k in range(0, len(objects), SEGMENT_ELEMENTS)
            ]
        elif group[0] == "joint" and joints:
            batch += objects
            batched += 1
            if batched == JOINT_BATCH:
                out.append((group, batch))
                batch, batched = [], 0
    if batch:
        out.append((("joint", -1), batch))
    return out


def _alike_elements(
    items: Items, objects: Sequence[int], settings: exu.SimulationSettings
) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """The triplets ("mass" or "stiffness", rows, cols, values) of a run of ``objects``, beam
    elements of one link, from exudyn's linearisation of the first of them alone, scattered
    onto each element's coordinates.

    A link's elements are alike: one section, one orientation, one length (each element's
    length is the distance of its stored end nodes, equal to rounding), so at the reference
    they share their mass and stiffness matrices, as :func:`_axial_link_stiffness` uses
    (tests/fem/test_exudyn_model.py checks the pieces against exudyn's linearisation of the
    whole model). Building an exudyn system of one element instead of the run's is what makes
    the linearisation cheap: adding the items costs more than linearising them.
    """
    first = items.objects[int(objects[0])]
    if any(type(items.objects[int(o)]) is not type(first) for o in objects):
        raise SolverError(SOLVER, "a link's elements are not of one type")  # pragma: no cover
    piece = _instantiate(items, objects[:1])
    mbs = piece.mbs
    count = _NODE_COORDINATES[type(items.nodes[int(first.nodeNumbers[0])])]
    # each element's coordinates, its nodes' in order: (E, slots)
    element_nodes = np.array([items.objects[int(o)].nodeNumbers for o in objects], dtype=int)
    slots = (items.node_coordinates[element_nodes][:, :, None] + np.arange(count)).reshape(
        len(objects), -1
    )
    size = int(mbs.systemData.ODE2Size())
    slot_of = np.empty(size, dtype=int)  # the first element's slot of each local coordinate
    for k, node in enumerate(first.nodeNumbers):
        start = int(mbs.GetNodeODE2Index(piece.nodes[int(node)]))
        slot_of[start : start + count] = k * count + np.arange(count)
    out = mbs.ComputeLinearizedSystem(settings, projectIntoConstraintNullspace=False)
    triplets = []
    for key, matrix in (("mass", np.asarray(out[0])), ("stiffness", np.asarray(out[1]))):
        r, c = np.nonzero(matrix)
        shape = (len(objects), len(r))
        triplets.append(
            (
                key,
                slots[:, slot_of[r]].ravel(),
                slots[:, slot_of[c]].ravel(),
                np.broadcast_to(matrix[r, c], shape).ravel(),
            )
        )
    return triplets


def _linearise_items(items: Items, *, joints: bool = True) -> LinearisedSystem:
    """Sparse M, K (per link and of the joints) and C^T of ``items`` from its pieces (with
    ``joints`` False, of the links' elements only)."""
    n = items.n_coordinates
    settings = simulation_settings()
    triplets: dict[object, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}

    def keep(key: object, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> None:
        triplets.setdefault(key, []).append((rows, cols, values))

    for group, objects in _pieces(items, joints=joints):
        if group[0] == "link":
            for key, rows, cols, values in _alike_elements(items, objects, settings):
                keep(group if key == "stiffness" else key, rows, cols, values)
            continue
        piece = _instantiate(items, objects)
        mbs = piece.mbs
        size = int(mbs.systemData.ODE2Size())
        to_global = np.empty(size, dtype=int)
        for node, local in piece.nodes.items():
            count = _NODE_COORDINATES[type(items.nodes[node])]
            if count:
                start = int(mbs.GetNodeODE2Index(local))
                to_global[start : start + count] = items.node_coordinates[node] + np.arange(count)
        out = mbs.ComputeLinearizedSystem(
            settings, projectIntoConstraintNullspace=False, returnConstraintJacobian=True
        )
        for key, matrix in (("mass", out[0]), (group if group[0] == "link" else "joints", out[1])):
            r, c = np.nonzero(matrix)
            keep(key, to_global[r], to_global[c], matrix[r, c])
        equations = [
            (o, items.object_equations[o]) for o in objects if items.object_equations[o] >= 0
        ]
        if equations:
            jacobian = np.asarray(out[3])
            local_rows = np.array(
                [mbs.systemData.GetObjectLTGAE(piece.objects[o])[0] for o, _ in equations]
            )
            global_rows = np.array([g for _, g in equations])
            block = jacobian[:, local_rows].T  # one row per equation
            r, c = np.nonzero(block)
            keep("constraints", global_rows[r], to_global[c], block[r, c])

    def assembled(key: object, shape: tuple[int, int]) -> sp.csr_matrix:
        parts = triplets.get(key, [])
        if not parts:
            return sp.csr_matrix(shape)
        rows, cols, values = (np.concatenate(v) for v in zip(*parts, strict=True))
        if shape[0] == shape[1]:  # exudyn's matrices are symmetric to rounding: made exactly
            rows, cols = np.concatenate([rows, cols]), np.concatenate([cols, rows])
            values = np.concatenate([values, values]) * 0.5
        return sp.csr_matrix((values, (rows, cols)), shape=shape)

    n_links = sum(1 for group in set(items.groups) if group[0] == "link")
    links = tuple(assembled(("link", i), (n, n)) for i in range(n_links))
    springs = assembled("joints", (n, n))
    return LinearisedSystem(
        mass=assembled("mass", (n, n)),
        stiffness=sp.csr_matrix(sum(links, springs)),
        constraints=assembled("constraints", (items.n_constraints, n)),
        link_stiffness=links,
        joint_stiffness=springs,
    )


def linearise(model: ExudynModel) -> LinearisedSystem:
    """M, K and the constraint Jacobian of ``model`` at its reference configuration.

    exudyn's ``ComputeLinearizedSystem`` (M and K of the ODE2 equations, and C from the
    algebraic equations, with no projection) on the pieces of the model (module docstring,
    "Linearisation"), scattered into sparse matrices.

    Returns
    -------
    LinearisedSystem
    """
    return _linearise_items(model.items)


# --------------------------------------------------------------------------------------------
# Coordinates relative to each link's rigid motion
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RelativeCoordinates:
    """Coordinates z in which the constraints hold exactly: q = B z (module docstring).

    For each link i in turn: its joint's rotation psi_i (elastic joints: relative to the end
    of link i - 1; pins: link i's rotation), then its elastic coordinates: Timoshenko, the 3
    coordinates of each beam node but the first, less the rigid motion of the link's base
    cross-section; Euler-Bernoulli, the stretch of the first node's slope, then the 4
    coordinates of each further node, less that motion.

    Attributes
    ----------
    basis : scipy.sparse.csr_matrix, shape (N, n_z)
        B; every constraint holds for every column (C B = 0 to rounding).
    elastic : tuple of ElasticMap
        For each link, S_i: its nodes' coordinates from its elastic coordinates alone (the
        rest of B on those nodes is a rigid motion, on which the link's stiffness vanishes).
    joint : ndarray of int, shape (n_links,)
        Index in z of psi_i, -1 for a rigid joint.
    pins : ndarray of int
        Indices in z of the pins' psi: no stiffness acts on them.
    """

    basis: sp.csr_matrix
    elastic: tuple[ElasticMap, ...]
    joint: np.ndarray
    pins: np.ndarray

    @property
    def size(self) -> int:
        """n_z, the number of degrees of freedom of the constrained model."""
        return int(self.basis.shape[1])

    def on_elastic(self, matrices: Sequence[sp.spmatrix]) -> sp.csr_matrix:
        """sum_i S_i^T A_i S_i of one matrix A_i (shape (N, N)) per link, shape (n_z, n_z).

        Each coordinate of a link's nodes is one elastic coordinate (times a weight) or none
        (the base cross-section's rigid motion), so this relabels A_i's entries.
        """
        n = self.basis.shape[0]
        rows, cols, values = [], [], []
        for elastic, matrix in zip(self.elastic, matrices, strict=True):
            target = np.full(n, -1, dtype=int)
            weight = np.zeros(n)
            target[elastic.rows] = elastic.cols
            weight[elastic.rows] = elastic.weights
            coo = sp.coo_matrix(matrix)
            keep = (target[coo.row] >= 0) & (target[coo.col] >= 0)
            r, c = coo.row[keep], coo.col[keep]
            rows.append(target[r])
            cols.append(target[c])
            values.append(coo.data[keep] * weight[r] * weight[c])
        size = self.size
        return sp.csr_matrix(
            (np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
            shape=(size, size),
        )


@dataclass(frozen=True)
class ElasticMap:
    """S_i of one link: coordinate ``rows[k]`` of the model moves by ``weights[k]`` times
    elastic coordinate ``cols[k]`` (each row at most once)."""

    rows: np.ndarray
    cols: np.ndarray
    weights: np.ndarray


def _elastic_sizes(manipulator: Manipulator, theory: str, elements: tuple[int, ...]) -> np.ndarray:
    """Elastic coordinates of each link (:class:`RelativeCoordinates`), shape (n_links,)."""
    counts = np.asarray(elements, dtype=int)
    return 6 * counts if theory == "timoshenko" else 4 * counts + 1


def reduced_size(manipulator: Manipulator, *, theory: str, elements: int | Sequence[int]) -> int:
    """Degrees of freedom of the exudyn model of ``manipulator`` (the most modes it has).

    One per elastic joint or pin, plus the elastic coordinates of every link (Timoshenko: 6
    an element; Euler-Bernoulli: 4 an element and 1).
    """
    counts = _link_elements(elements, manipulator.n_links)
    joints = sum(1 for joint in manipulator.joints if not joint.is_rigid)
    return int(_elastic_sizes(manipulator, theory, counts).sum()) + joints


def relative_coordinates(model: ExudynModel) -> RelativeCoordinates:
    """The basis B of the constrained model's coordinates (:class:`RelativeCoordinates`),
    q = B z of docs/FORMULATION.md (X.2).

    The base frame F_i of link i (translation U and rotation Theta of its first
    cross-section, each a row over z) is that of the end of link i - 1, turned by psi_i; a
    node at offset (dx, dy) from the link's origin moves by U + Theta (-dy, dx) (and turns by
    Theta: its rotation, or its slope by Theta (-sin phi, cos phi)), plus its elastic
    coordinates. A frame is kept as a dense 3 x k block over the k columns of z it depends
    on; one product per link, no loop over elements.
    """
    man = model.manipulator
    timoshenko = model.theory == "timoshenko"
    per = 3 if timoshenko else 4
    sizes = _elastic_sizes(man, model.theory, model.elements)
    rigid_joint = np.array([j.is_rigid for j in man.joints])
    # z: psi_i (elastic joints and pins), then the elastic coordinates of link i
    widths = sizes + ~rigid_joint
    starts = np.concatenate([[0], np.cumsum(widths)[:-1]]) + ~rigid_joint
    joint = np.where(rigid_joint, -1, starts - 1)
    n_z = int(widths.sum())
    rows_out: list[np.ndarray] = []
    cols_out: list[np.ndarray] = []
    vals_out: list[np.ndarray] = []
    elastic: list[sp.csr_matrix] = []

    def put(rows: np.ndarray, cols: np.ndarray, block: np.ndarray) -> None:
        """Rows ``rows`` of B are ``block`` (len(rows) x len(cols)) on columns ``cols``."""
        r, c = np.nonzero(block)  # a rotation row carries no translation columns
        rows_out.append(rows[r].astype(np.int32))
        cols_out.append(cols[c].astype(np.int32))
        vals_out.append(block[r, c])

    frame_cols = np.zeros(0, dtype=int)
    frame = np.zeros((3, 0))
    angles = man.absolute_angles
    for i in range(man.n_links):
        if man.joints[i].is_pin:
            # a pin's psi_i is link i's rotation itself: the pin frees it from link i-1's end,
            # whose rotation (through a light link, nearly the same motion of everything
            # beyond in mass) would otherwise be condensed away by cancellation
            frame = np.hstack([frame * [[1.0], [1.0], [0.0]], [[0.0], [0.0], [1.0]]])
            frame_cols = np.append(frame_cols, joint[i])
        elif joint[i] >= 0:  # turned by psi_i
            frame_cols = np.append(frame_cols, joint[i])
            frame = np.hstack([frame, [[0.0], [0.0], [1.0]]])
        nodes, x = model.link_nodes[i], model.link_node_x[i]
        phi = float(angles[i])
        c, s = math.cos(phi), math.sin(phi)
        dx, dy = x * c, x * s
        rigid = np.zeros((per * len(nodes), 3))
        rigid[0::per, 0] = 1.0
        rigid[1::per, 1] = 1.0
        rigid[0::per, 2] = -dy
        rigid[1::per, 2] = dx
        if timoshenko:
            rigid[2::per, 2] = 1.0
        else:
            rigid[2::per, 2] = -s
            rigid[3::per, 2] = c
        rows = (nodes[:, None] + np.arange(per)).ravel()
        own = starts[i] + np.arange(int(sizes[i]))
        if timoshenko:
            e_rows, e_cols, e_vals = rows[per:], own, np.ones(len(own))
        else:  # the first node's slope stretches along (c, s)
            e_rows = np.concatenate([rows[2:4], rows[per:]])
            e_cols = np.concatenate([[own[0], own[0]], own[1:]])
            e_vals = np.concatenate([[c, s], np.ones(len(own) - 1)])
        elastic.append(ElasticMap(rows=e_rows, cols=e_cols, weights=e_vals))
        rows_out.append(e_rows.astype(np.int32))
        cols_out.append(e_cols.astype(np.int32))
        vals_out.append(e_vals)
        shared = timoshenko and i > 0 and man.joints[i].is_rigid  # placed as link i-1's end
        first = per if shared else 0
        put(rows[first:], frame_cols, rigid[first:] @ frame)
        # the frame of the end cross-section: its node's translation, and the rotation of
        # the frame plus the end node's own (Euler-Bernoulli: of its slope, -s d_x + c d_y)
        transport = np.array([[1.0, 0.0, -dy[-1]], [0.0, 1.0, dx[-1]], [0.0, 0.0, 1.0]])
        end = own[-per:]
        turn = np.eye(3) if timoshenko else np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -s, c]])
        end_cols = np.concatenate([frame_cols, end])
        end_frame = np.hstack([transport @ frame, turn])
        for body, _, at_end in model.joint_bodies[model.joint_bodies[:, 1] == i]:
            cols, block = (end_cols, end_frame) if at_end else (frame_cols, frame)
            put(body + np.arange(3), cols, block)
        frame_cols, frame = end_cols, end_frame
    basis = sp.csr_matrix(
        (np.concatenate(vals_out), (np.concatenate(rows_out), np.concatenate(cols_out))),
        shape=(model.n_coordinates, n_z),
    )
    pins = np.array([joint[i] for i, j in enumerate(man.joints) if j.is_pin], dtype=int)
    return RelativeCoordinates(basis=basis, elastic=tuple(elastic), joint=joint, pins=pins)


# --------------------------------------------------------------------------------------------
# The eigen solution
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Modes:
    """The lowest modes of a linearised exudyn model.

    Attributes
    ----------
    eigenvalues : ndarray, shape (m,)
        omega^2, (rad/s)^2, ascending; the rigid-body modes of pins exactly 0.
    coordinates : ndarray, shape (n_z, m)
        The modes in the relative coordinates z, M_z-orthonormal.
    relative : RelativeCoordinates
        The coordinates z (B maps them to exudyn's).
    stiffness : scipy.sparse.csc_matrix, shape (n_z, n_z)
        K_z of the pencil solved: each link's stiffness on its elastic coordinates, the
        joint springs on their psi.
    model_mass : scipy.sparse.csr_matrix, shape (N, N)
        exudyn's M; the pencil's is M_z = B^T M B (:attr:`mass`).
    residuals : ndarray, shape (m,)
        Normwise backward error of each pair, ||K_z z - lambda M_z z|| /
        ((||K_z|| + |lambda| ||M_z||) ||z||) in 1-norms; 0 for the rigid-body modes.
    rounding : ndarray, shape (m,)
        eps |z|^T |K_z| |z|, (rad/s)^2: the largest first-order change of each eigenvalue if
        every entry of exudyn's stiffness were off by one rounding of itself.
    noise : ndarray, shape (m,)
        eps sqrt(sum_ij (K_z,ij z_i z_j)^2), (rad/s)^2: the same for independent roundings.
    cancellation : ndarray, shape (m,)
        eps z_E^T M_EE z_E of each M-normalised elastic mode: the relative rounding of its
        mass as condensed on the pins, M_EE - W W^T (0 without pins). About eps for most
        arms; 1e-2 for a 0.24 mm link carrying three tonnes from a pinned shoulder, where it
        is the size of the error of the frequencies it gives, which no second mesh shows.
    method : str
        How the eigenproblem was solved.
    """

    eigenvalues: np.ndarray
    coordinates: np.ndarray
    relative: RelativeCoordinates
    stiffness: sp.csc_matrix
    model_mass: sp.csr_matrix
    residuals: np.ndarray
    rounding: np.ndarray
    noise: np.ndarray
    cancellation: np.ndarray
    method: str

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies sqrt(omega^2) / (2 pi), Hz, shape (m,)."""
        return np.sqrt(self.eigenvalues) / (2.0 * math.pi)

    @functools.cached_property
    def vectors(self) -> np.ndarray:
        """Mode shapes in the model's ODE2 coordinates, M-orthonormal, satisfying the
        constraints, shape (N, m)."""
        return np.asarray(self.relative.basis @ self.coordinates)

    @functools.cached_property
    def mass(self) -> sp.csc_matrix:
        """M_z = B^T M B, shape (n_z, n_z) (formed on first use)."""
        b = self.relative.basis
        m_z = b.T @ self.model_mass @ b
        return sp.csc_matrix(0.5 * (m_z + m_z.T))

    @property
    def basis(self) -> sp.csr_matrix:
        """B, the null-space basis of the constraints used, shape (N, n_z)."""
        return self.relative.basis

    @property
    def reduced_size(self) -> int:
        """Number of unknowns of the reduced problem, n_z = N - n_constraints."""
        return self.relative.size

    @property
    def n_rigid(self) -> int:
        """Number of rigid-body modes returned (one per pin, at most the modes asked)."""
        return int(np.count_nonzero(self.eigenvalues == 0.0))


def _reduced_stiffness(lin: LinearisedSystem, relative: RelativeCoordinates) -> sp.csc_matrix:
    """K_z = sum_i S_i^T K_i S_i + B^T K_joints B, symmetric."""
    b = relative.basis
    k_z = relative.on_elastic(lin.link_stiffness)
    if lin.joint_stiffness.nnz:  # no spring: rigid joints and pins only
        k_z = k_z + b.T @ lin.joint_stiffness @ b
    return sp.csc_matrix(0.5 * (k_z + k_z.T))


@dataclass(frozen=True)
class _MassProduct:
    """x -> M_z x = B^T (M (B x)), without forming M_z (whose fill grows with the cube of the
    number of links: every link's frame depends on all earlier ones).

    B^T is transposed once here: the Lanczos solve applies the product some hundred times,
    and a transpose on each call took a third of it.
    """

    basis: sp.csr_matrix
    transposed: sp.csr_matrix
    mass: sp.csr_matrix

    @classmethod
    def of(cls, b: sp.spmatrix, mass: sp.spmatrix) -> _MassProduct:
        return cls(basis=sp.csr_matrix(b), transposed=sp.csr_matrix(b.T), mass=sp.csr_matrix(mass))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.transposed @ (self.mass @ (self.basis @ x)))


def _check_constraints(
    model: ExudynModel, lin: LinearisedSystem, relative: RelativeCoordinates
) -> None:
    c, b = lin.constraints, relative.basis
    if c.shape[0] == 0:  # pragma: no cover - every manipulator is tied to ground
        return
    residual = abs(c @ b).max()
    arm = model.manipulator
    shortest = min(link.length / n for link, n in zip(arm.links, model.elements, strict=True))
    bound = _CONSTRAINT_TOL * np.finfo(float).eps * arm.total_length / shortest * abs(c).max()
    if not residual <= bound:  # pragma: no cover - a builder bug
        raise SolverError(
            SOLVER,
            f"the relative coordinates break a constraint: |C B| = {residual:.3e}, more than "
            f"the rounding bound {bound:.3e}",
        )


def _banded_factor(k_ee: sp.spmatrix) -> ScaledCholesky | None:
    """K_EE's banded Cholesky factor (:class:`fem.spectrum.ScaledCholesky`), or None where its
    band is wider than :data:`_BAND_LIMIT` or the factorisation fails (then SuperLU serves)."""
    coo = sp.coo_matrix(k_ee)
    if coo.nnz and int(np.abs(coo.row - coo.col).max()) > _BAND_LIMIT:
        return None
    try:
        return ScaledCholesky.of(k_ee)
    except np.linalg.LinAlgError:
        return None


def _elastic_eigen(
    k_ee: sp.csc_matrix,
    m_ee: _MassProduct,
    w: np.ndarray,
    count: int,
    factor: ScaledCholesky | None,
    lu: spla.SuperLU | None,
) -> tuple[np.ndarray, np.ndarray, str]:
    """The ``count`` lowest pairs of K x = lambda S x, S = M - W W^T (M condensed on the
    pins), K symmetric positive definite (factorised: ``factor``, its banded Cholesky factor,
    or else ``lu``); x S-orthonormal."""
    n = k_ee.shape[0]
    if n <= _DENSE_SIZE or count >= n - 1:
        s_dense = m_ee(np.eye(n)) - w @ w.T
        s_dense = 0.5 * (s_dense + s_dense.T)
        # the inverted pencil S x = mu K x: K's Cholesky factor is that of independent link
        # blocks, accurate however the blocks differ in scale; the largest mu = 1 / lambda
        mu, x = scipy.linalg.eigh(s_dense, k_ee.toarray(), subset_by_index=[n - count, n - 1])
        mu, x = mu[::-1], x[:, ::-1]
        return 1.0 / mu, x / np.sqrt(mu), "scipy.linalg.eigh of the inverted pencil (dense)"
    if w.shape[1]:

        def condensed_product(v: np.ndarray) -> np.ndarray:
            return m_ee(v) - w @ (w.T @ v)

    else:  # no pins: S is M_EE itself (the product called directly, no operator wrapper)
        condensed_product = m_ee
    start = np.random.default_rng(_LANCZOS_SEED).standard_normal(n)
    ncv = min(n, max(2 * count + 1, 20))
    if factor is not None:
        return _standard_lanczos(factor, condensed_product, count, start, ncv)
    assert lu is not None
    inverse = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    condensed = spla.LinearOperator((n, n), matvec=condensed_product, dtype=float)

    def lanczos(inner: str) -> tuple[np.ndarray, np.ndarray]:
        """Shift-invert at 0 in S's inner product ("mass"), or the inverted pencil
        S x = mu K x in K's ("stiffness"); lambda ascending, x S-normalised."""
        nonlocal ncv
        while True:
            try:
                if inner == "mass":
                    values, x = spla.eigsh(
                        k_ee,
                        k=count,
                        M=condensed,
                        sigma=0.0,
                        which="LM",
                        OPinv=inverse,
                        v0=start,
                        ncv=ncv,
                    )
                    order = np.argsort(values)
                    return values[order], x[:, order]
                mu, x = spla.eigsh(
                    condensed, k=count, M=k_ee, Minv=inverse, which="LA", v0=start, ncv=ncv
                )
                order = np.argsort(-mu)
                mu, x = mu[order], x[:, order]
                with np.errstate(divide="ignore", invalid="ignore"):
                    return np.where(mu > 0, 1.0 / mu, -np.inf), x / np.sqrt(np.abs(mu))
            except (spla.ArpackError, RuntimeError) as exc:
                # ARPACK's advice for its error 3 (no shifts could be applied): a larger basis
                if ncv >= n or ncv >= 4 * count + 40:
                    raise SolverError(
                        SOLVER, f"the shift-invert Lanczos solve failed: {exc}"
                    ) from None
                ncv = min(n, 2 * ncv)

    values, x = lanczos("mass")
    if np.all(values > 0.0):
        return values, x, "scipy.sparse.linalg.eigsh (shift-invert, sigma = 0)"
    # S lost its definiteness to rounding (a light link's motion that moves far heavier ones
    # as a joint rotation does): in K's inner product that rounding touches only the smallest
    # mu, the highest frequencies, not the ones wanted
    values, x = lanczos("stiffness")
    return values, x, "scipy.sparse.linalg.eigsh (inverted pencil in K's inner product)"


def _standard_lanczos(
    factor: ScaledCholesky,
    condensed_product: Callable[[np.ndarray], np.ndarray],
    count: int,
    start: np.ndarray,
    ncv: int,
) -> tuple[np.ndarray, np.ndarray, str]:
    """The ``count`` lowest pairs of K x = lambda S x from the largest mu of the standard
    symmetric form Z^T S Z y = mu y, Z^T K Z = I (Z = D U^-1 from ``factor``), x = Z y, with
    Lanczos in the Euclidean inner product: one product with S and two banded triangular
    solves a step, where the shift-invert mode in S's inner product takes two or three
    products with S more a step (ARPACK's reorthogonalisation in that inner product) and
    loses orthogonality where rounding leaves S indefinite. Rounding touches only the
    smallest mu there (the highest frequencies), not the wanted ones."""
    n = len(start)

    def whitened(y: np.ndarray) -> np.ndarray:
        return factor.whiten(condensed_product(factor.whiten(y)), transpose=True)

    op = spla.LinearOperator((n, n), matvec=whitened, dtype=float)
    while True:
        try:
            mu, y = spla.eigsh(op, k=count, which="LA", v0=start, ncv=ncv)
            break
        except (spla.ArpackError, RuntimeError) as exc:
            # ARPACK's advice for its error 3 (no shifts could be applied): a larger basis
            if ncv >= n or ncv >= 4 * count + 40:
                raise SolverError(SOLVER, f"the Lanczos solve failed: {exc}") from None
            ncv = min(n, 2 * ncv)
    order = np.argsort(-mu)
    mu, x = mu[order], factor.whiten(y[:, order])
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.where(mu > 0, 1.0 / mu, -np.inf)
    return (
        values,
        x / np.sqrt(np.abs(mu)),
        "scipy.sparse.linalg.eigsh (inverted pencil in standard form, K's banded Cholesky factor)",
    )


def _refined(
    k_z: sp.csc_matrix,
    mass_times,
    z: np.ndarray,
    values: np.ndarray,
    loose: np.ndarray,
    n_rigid: int,
    elastic: np.ndarray,
    solve_k: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """The elastic modes z[:, n_rigid:] after one Davidson step on the modes ``loose``.

    Shift-invert Lanczos at 0 leaves vector errors of about eps lambda_k / lambda_1 in mode
    k (the rounding of the inverted operator is eps / lambda_1), a backward error of that
    size where a very soft mode (a 1e-2 N m/rad spring) sits below stiff ones. The
    corrections t = K^-1 (K z - lambda M z), M-orthogonalised against all modes, added to the
    basis and a Rayleigh-Ritz step on it remove them (K^-1 is the exact preconditioner for
    the stiff components the error lives in); the rigid-body modes stay as they are.
    """
    count = z.shape[1] - n_rigid
    r = k_z @ z[:, loose] - mass_times(z[:, loose]) * values[loose]
    t = np.zeros_like(r)
    t[elastic] = solve_k(np.ascontiguousarray(r[elastic]))
    t /= np.sqrt(np.maximum(np.einsum("ij,ij->j", t, mass_times(t)), np.finfo(float).tiny))
    for _ in range(2):  # twice: classical Gram-Schmidt in the M inner product
        t -= z @ (z.T @ mass_times(t))
    gram = t.T @ mass_times(t)
    w, u = np.linalg.eigh(0.5 * (gram + gram.T))
    keep = w > _NEW_DIRECTION  # what is left of a unit correction that z does not span
    if not keep.any():
        return z
    t = (t @ u[:, keep]) / np.sqrt(w[keep])
    v = np.hstack([z[:, n_rigid:], t])
    a = v.T @ (k_z @ v)
    g = v.T @ mass_times(v)
    try:
        _, y = scipy.linalg.eigh(0.5 * (a + a.T), 0.5 * (g + g.T), subset_by_index=[0, count - 1])
    except np.linalg.LinAlgError:  # the basis lost independence to rounding: keep z
        return z
    out = z.copy()
    out[:, n_rigid:] = v @ y
    return out


def eigen(model: ExudynModel, lin: LinearisedSystem, *, modes: int) -> Modes:
    """The ``modes`` lowest modes of the linearised ``model`` under its constraints.

    In the relative coordinates (:func:`relative_coordinates`): the rigid-body modes of the
    pins exactly (0, one per pin), the elastic ones from the pencil condensed on the pins
    (module docstring, "Eigen solution").

    Parameters
    ----------
    model : ExudynModel
    lin : LinearisedSystem
        :func:`linearise` of ``model``.
    modes : int
        Number of lowest modes, >= 1.

    Returns
    -------
    Modes

    Raises
    ------
    OptionError
        (a ValueError) If the model has fewer degrees of freedom than ``modes``.
    SolverError
        If an elastic eigenvalue is not positive, or ARPACK fails.
    """
    return _eigen(model, lin, modes=modes, estimates=True)


def _eigen(model: ExudynModel, lin: LinearisedSystem, *, modes: int, estimates: bool) -> Modes:
    """:func:`eigen`; without ``estimates`` the rounding, noise and cancellation of the modes
    are left at 0 (a second mesh of an error estimate, whose eigenvalues alone are used)."""
    relative = relative_coordinates(model)
    _check_constraints(model, lin, relative)
    k_z = _reduced_stiffness(lin, relative)
    b, mass = relative.basis, lin.mass
    size = relative.size
    _check_fits(model.manipulator, model.theory, modes, model.elements)
    pins = relative.pins
    elastic = np.setdiff1d(np.arange(size), pins)
    n_rigid = min(len(pins), modes)
    # rigid-body modes: the pins' psi, M-orthonormalised (Cholesky of M_PP)
    m_pz = (
        np.asarray((b.T @ (mass @ b[:, pins])).todense()).T  # rows P of M_z
        if len(pins)
        else np.zeros((0, size))
    )
    m_pp = 0.5 * (m_pz[:, pins] + m_pz[:, pins].T)
    chol = scipy.linalg.cholesky(m_pp, lower=True) if len(pins) else np.zeros((0, 0))
    m_pe = m_pz[:, elastic]
    # S = M_EE - W W^T, W = (L^-1 M_PE)^T: the mass seen by elastic motions M-orthogonal to
    # the rigid ones, x_P = -M_PP^-1 M_PE x_E
    w = (
        scipy.linalg.solve_triangular(chol, m_pe, lower=True).T
        if len(pins)
        else np.zeros((len(elastic), 0))
    )
    z = np.zeros((size, modes))
    values = np.zeros(modes)
    if n_rigid:
        rigid = scipy.linalg.solve_triangular(chol.T, np.eye(len(pins)), lower=False)
        z[pins, :n_rigid] = rigid[:, :n_rigid]
    count = modes - n_rigid
    method = "rigid-body modes of the pins only"
    solve_k: Callable[[np.ndarray], np.ndarray] | None = None
    mass_times = _MassProduct.of(b, mass)
    if count:
        # without pins the elastic coordinates are all of them
        k_ee = sp.csc_matrix(k_z[elastic][:, elastic]) if len(pins) else k_z
        elastic_mass = _MassProduct.of(b[:, elastic], mass) if len(pins) else mass_times
        # K_z's elastic block: independent link blocks and springs, symmetric positive
        # definite and banded (each link's coordinates in turn): its banded Cholesky factor
        # treats each link as a lone block; where the band is wide, SuperLU with the diagonal
        # pivots of a symmetric ordering (safe for such a matrix, LDL^T-like)
        factor = _banded_factor(k_ee)
        lu = None
        if factor is None:
            lu = spla.splu(k_ee, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0)
            solve_k = lu.solve
        else:
            solve_k = factor.solve
        lam, x, method = _elastic_eigen(k_ee, elastic_mass, w, count, factor, lu)
        bad = np.flatnonzero(~(lam > 0.0))
        if len(bad):
            # K_EE and S are positive definite, so only rounding makes an eigenvalue negative
            raise SolverError(
                SOLVER,
                f"non-positive eigenvalue {lam[bad[0]]:.3e} (rad/s)^2 of an elastic mode, "
                "which this model cannot have (its stiffness and condensed mass are positive "
                "definite): the eigenproblem is too ill-conditioned for exudyn's solve, "
                "typically a very soft joint or a thin link carrying far heavier ones; use the "
                "exact solver (--solver analytic)",
                mode=int(n_rigid + bad[0] + 1),
            )
        z[elastic, n_rigid:] = x
        if len(pins):
            z[pins, n_rigid:] = -scipy.linalg.solve_triangular(chol.T, w.T @ x, lower=False)
    kz, mz = np.asarray(k_z @ z), mass_times(z)
    if count:
        # Rayleigh quotients of the Lanczos vectors: the Ritz values of the inverted operator
        # carry its rounding, eps mu_1 = eps / lambda_1 absolutely, which is eps lambda_k /
        # lambda_1 relative on mode k (1.5e-5 on a mode 6.6e10 above the softest one, a
        # 0.01 N m/rad spring's); the quotients are accurate to the square of the vectors'
        # error. Both quadratic forms are sums of positive terms here: no cancellation.
        quotient = np.einsum("ij,ij->j", z, kz)[n_rigid:] / np.einsum("ij,ij->j", z, mz)[n_rigid:]
        order = n_rigid + np.argsort(quotient, kind="stable")
        values[n_rigid:] = np.sort(quotient, kind="stable")
        z[:, n_rigid:], kz[:, n_rigid:], mz[:, n_rigid:] = z[:, order], kz[:, order], mz[:, order]
        scale = 1.0 / np.sqrt(np.einsum("ij,ij->j", z, mz))
        z, kz, mz = z * scale, kz * scale, mz * scale
    # consistent norms: vector 1-norms and the induced matrix 1-norm (M_z's estimated,
    # Hager's and Higham's estimator, which does not form it and is the same on every call)
    norm_k = spla.norm(k_z, 1)
    norm_m = onenorm_estimate(mass_times, size) if size > 1 else float(np.abs(mz).sum())

    def backward_errors() -> np.ndarray:
        residual = np.abs(kz - mz * values).sum(axis=0)
        scale = (norm_k + np.abs(values) * norm_m) * np.abs(z).sum(axis=0)
        return residual / np.where(scale > 0, scale, 1.0)

    residuals = backward_errors()
    loose = n_rigid + np.flatnonzero(residuals[n_rigid:] > 0.01 * BACKWARD_ERROR_WARN)
    if len(loose) and solve_k is not None:
        z = _refined(k_z, mass_times, z, values, loose, n_rigid, elastic, solve_k)
        kz, mz = np.asarray(k_z @ z), mass_times(z)
        values[n_rigid:] = np.einsum("ij,ij->j", z, kz)[n_rigid:]
        method += ", refined by one Davidson step"
        residuals = backward_errors()
    eps = np.finfo(float).eps
    rounding, noise, cancellation = np.zeros(modes), np.zeros(modes), np.zeros(modes)
    if estimates:
        absz = np.abs(z)
        rounding = eps * np.einsum("ij,ij->j", absz, np.asarray(abs(k_z) @ absz))
        noise = eps * np.sqrt(np.einsum("ij,ij->j", z**2, np.asarray(k_z.multiply(k_z) @ z**2)))
    # the mass condensed on the pins is M_EE - W W^T: a mode whose unit mass is that small
    # difference of its two terms (a light link's own motion that moves far heavier ones as a
    # pin's rotation does) has S rounded by eps times them
    if estimates and len(pins) and count:
        ze = z[elastic, n_rigid:]
        cancellation[n_rigid:] = eps * np.einsum("ij,ij->j", ze, elastic_mass(ze))
    return Modes(
        eigenvalues=values,
        coordinates=z,
        relative=relative,
        stiffness=k_z,
        model_mass=mass,
        residuals=residuals,
        rounding=rounding,
        noise=noise,
        cancellation=cancellation,
        method=method + ", in coordinates relative to each link's rigid motion",
    )


def _axial_link_stiffness(model: ExudynModel) -> tuple[sp.csr_matrix, ...]:
    """Each link's stiffness with only its axial stiffness kept, shape (N, N) each.

    exudyn linearises one element of the link, with bending and shear stiffness set to zero,
    in a system of its own; the matrix is scattered onto every element of the link. A link's
    elements are alike (one section, one orientation, lengths equal to rounding), so at the
    straight reference they share one stiffness matrix: this equals the linearisation of a
    whole axial-only model (tests/fem/test_exudyn_model.py) at the cost of one element a
    link instead of a second model (a fifth of a solve at 29 elements a link).
    """
    items, settings = model.items, simulation_settings()
    n = model.n_coordinates
    out = []
    for nodes, elements in zip(model.link_nodes, model.link_elements, strict=True):
        element = copy.copy(items.objects[int(elements[0])])
        count = _NODE_COORDINATES[type(items.nodes[element.nodeNumbers[0]])]
        sc = exu.SystemContainer()
        mbs = sc.AddSystem()
        local = [int(mbs.AddNode(items.nodes[k])) for k in element.nodeNumbers]
        element.nodeNumbers = local
        element.bendingStiffness = 0.0
        if hasattr(element, "shearStiffness"):
            element.shearStiffness = 0.0
        mbs.AddObject(element)
        mbs.Assemble()
        k_e = np.asarray(
            mbs.ComputeLinearizedSystem(settings, projectIntoConstraintNullspace=False)[1]
        )
        # the element's coordinates in (node, coordinate) order
        starts = np.array([int(mbs.GetNodeODE2Index(k)) for k in local])
        local_index = (starts[:, None] + np.arange(count)).ravel()
        k_e = k_e[np.ix_(local_index, local_index)]
        k_e = 0.5 * (k_e + k_e.T)  # symmetric to rounding: made exactly, as _linearise_items
        # element e's nodes are the link's nodes e * (per - 1) ... e * (per - 1) + per - 1
        per, n_el = len(local), len(elements)
        element_nodes = np.asarray(nodes)[np.arange(n_el)[:, None] * (per - 1) + np.arange(per)]
        index = (element_nodes[:, :, None] + np.arange(count)).reshape(n_el, -1)
        shape = (n_el, *k_e.shape)
        rows = np.broadcast_to(index[:, :, None], shape).ravel()
        cols = np.broadcast_to(index[:, None, :], shape).ravel()
        values = np.broadcast_to(k_e, shape).ravel()
        out.append(sp.csr_matrix((values, (rows, cols)), shape=(n, n)))
    return tuple(out)


def axial_energy_fraction(model: ExudynModel, lin: LinearisedSystem, found: Modes) -> np.ndarray:
    """Axial share of each mode's strain energy, z^T K_axial,z z / z^T K_z z:
    docs/FORMULATION.md (S.2).

    K_axial is the links' stiffness with bending and shear stiffness (and the joints'
    springs) set to zero (:func:`_axial_link_stiffness`), on the same relative coordinates.
    At the unstressed straight reference the strain energy of both element types is the sum
    of an axial, a shear and a bending part with no coupling, so the quotient is the axial
    share.

    Returns
    -------
    ndarray, shape (m,)
        In [0, 1]; NaN for the rigid-body modes of pins.
    """
    links = _axial_link_stiffness(model)
    z = found.coordinates
    k_axial = found.relative.on_elastic(links)
    num = np.einsum("ij,ij->j", z, np.asarray(k_axial @ z))
    den = np.einsum("ij,ij->j", z, np.asarray(found.stiffness @ z))
    fraction = np.clip(num / np.where(den > 0, den, 1.0), 0.0, 1.0)
    fraction[found.eigenvalues == 0.0] = np.nan
    return fraction


# --------------------------------------------------------------------------------------------
# The default mesh
# --------------------------------------------------------------------------------------------


def link_wavenumbers(manipulator: Manipulator, *, theory: str, omega: float) -> np.ndarray:
    """The largest wavenumber of harmonic motion at ``omega`` in each link, 1/m.

    The larger of the bending and the axial wavenumber: Euler-Bernoulli
    alpha = (omega^2 rho S / (E I))^(1/4); Timoshenko lambda_2, the root of the oscillating
    pair, lambda_2^2 = (omega^2 rho I (1 + a) + sqrt(D)) / (2 E I), a = E / (k G),
    D = omega^4 rho^2 I^2 (1 - a)^2 + 4 omega^2 rho S E I (docs/FORMULATION.md (F.5, F.6);
    real at every frequency, below and above the cut-off); axial omega / c, c = sqrt(E / rho).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli"}
    omega : float
        Circular frequency, rad/s, >= 0.

    Returns
    -------
    ndarray, shape (n_links,)
    """
    links = manipulator.links
    w2 = float(omega) ** 2
    ei = np.array([link.EI for link in links])
    rho_s = np.array([link.rhoS for link in links])
    axial = float(omega) / np.array([link.material.wave_speed for link in links])
    tim = theory == "timoshenko"
    rho_i = np.array([link.rhoI if tim else 0.0 for link in links])
    kgs = np.array([link.kGS if tim else np.inf for link in links])
    bending = largest_bending_wavenumber(w2, ei, rho_s, rho_i, kgs, tim)
    return np.maximum(bending, axial)


@dataclass(frozen=True)
class Mesh:
    """The default mesh of a manipulator, from :func:`default_mesh`.

    Attributes
    ----------
    elements : tuple of int
        Elements of each link, shape (n_links,).
    wavenumbers : tuple of float
        k_i L_i of each link at ``omega`` (dimensionless).
    omega : float
        The highest requested natural frequency as the pre-solve found it, rad/s.
    presolve_elements : int
        Elements a link of the pre-solve.
    capped : bool
        Whether a link's count was cut to MAX_ELEMENTS (the accuracy the rule aims at is
        then not reached on that link).
    elapsed_s : float
        Time of the pre-solve(s), s.
    """

    elements: tuple[int, ...]
    wavenumbers: tuple[float, ...]
    omega: float
    presolve_elements: int
    capped: bool
    elapsed_s: float


def _mesh_text(counts: Sequence[int]) -> str:
    """``"4 elements a link"`` or ``"elements 3, 5, 2 on links 1-3"``."""
    if len(set(counts)) == 1:
        return f"{counts[0]} element{'s' if counts[0] != 1 else ''} a link"
    return f"elements {', '.join(str(n) for n in counts)} on links 1-{len(counts)}"


def _check_fits(
    manipulator: Manipulator, theory: str, modes: int, counts: Sequence[int] | None = None
) -> None:
    """Refuse (OptionError) more modes than the model on ``counts`` (None: at MAX_ELEMENTS a
    link, the finest default mesh) has degrees of freedom."""
    most = reduced_size(manipulator, theory=theory, elements=counts or MAX_ELEMENTS)
    if modes > most:
        mesh = (
            f"at its finest default mesh ({MAX_ELEMENTS} elements a link)"
            if counts is None
            else f"on {_mesh_text(counts)}"
        )
        raise OptionError(
            "modes",
            str(modes),
            f"at most {most}, the degrees of freedom of the exudyn model {mesh}",
        )


def default_mesh(manipulator: Manipulator, *, theory: str = "timoshenko", modes: int = 10) -> Mesh:
    """The elements of each link that :func:`solve` uses when ``elements`` is not given.

    A coarse exudyn solve of the same model (PRESOLVE_ELEMENTS a link) gives the highest of
    the ``modes`` lowest natural frequencies, omega_m; each link gets
    N_i = clamp(ceil(C k_i L_i) + MESH_MARGIN, MIN_ELEMENTS, MAX_ELEMENTS), with k_i the
    largest wavenumber of link i at omega_m (:func:`link_wavenumbers`) and C = MESH_FACTOR of
    the theory (docs/FORMULATION.md (X.3)). Every requested mode has frequency <= omega_m,
    hence wavenumbers <= k_i, and
    a frequency error of at most about c (k_i h_i)^4 from link i; the coarse omega_m is an
    overestimate (the elements converge from above), which only adds elements.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli"}
    modes : int
        Number of lowest modes the mesh is for, >= 1.

    Returns
    -------
    Mesh

    Raises
    ------
    SolverError, ValueError
        As :func:`solve`.
    """
    check_modes(modes)
    _check_theory(theory)
    _check_fits(manipulator, theory, modes)
    start = time.perf_counter()
    lengths = np.array([link.length for link in manipulator.links])
    coarse = max(PRESOLVE_ELEMENTS, math.ceil(modes / manipulator.n_links))
    while True:
        model = build(manipulator, theory=theory, elements=coarse)
        found = eigen(model, linearise(model), modes=modes)
        omega = float(np.sqrt(found.eigenvalues[-1]))
        kl = link_wavenumbers(manipulator, theory=theory, omega=omega) * lengths
        finer = math.ceil(kl.max() / PRESOLVE_RESOLUTION)
        if finer <= coarse or coarse >= MAX_ELEMENTS:
            break
        coarse = min(finer, MAX_ELEMENTS)
    wanted = np.ceil(MESH_FACTOR[theory] * kl).astype(int) + MESH_MARGIN
    elements = np.clip(wanted, MIN_ELEMENTS, MAX_ELEMENTS)
    return Mesh(
        elements=tuple(int(n) for n in elements),
        wavenumbers=tuple(float(x) for x in kl),
        omega=omega,
        presolve_elements=coarse,
        capped=bool(np.any(wanted > MAX_ELEMENTS)),
        elapsed_s=time.perf_counter() - start,
    )


# --------------------------------------------------------------------------------------------
# Memory
# --------------------------------------------------------------------------------------------

#: What any solve allocates beyond the interpreter with flexmodes and exudyn imported
#: (exudyn's solver state, scipy's workspaces: measured 1 to 10 MB for the smallest
#: requests).
BASE_BYTES = 8 * 2**20
#: Peak bytes a solve holds per element of its mesh beyond the Lanczos vectors: the recorded
#: exudyn items, the pieces' sparse M and K as they are assembled and kept per link, the
#: basis, K_z and its factorisation (measured 10.8 kB Timoshenko and 7.8 kB Euler-Bernoulli
#: on the three-link arm at 2000 elements a link; rounded up).
BYTES_PER_ELEMENT: dict[str, int] = {"timoshenko": 12_000, "euler-bernoulli": 9_000}
#: Bytes per entry of the links' frames in B (node coordinate x column of an earlier link's
#: end, counted as :func:`_frame_entries` does; their number grows as the square of the
#: number of links), as assembled from coordinates and kept (measured 21 and 27 bytes on a
#: 200-link chain, Timoshenko and Euler-Bernoulli).
BYTES_PER_FRAME_ENTRY = 32
#: Copies of the n_z x m modes held at the peak of a solve: the Lanczos vectors, z, K_z z,
#: M_z z and its two intermediates (measured 5.2 beside the Lanczos basis of 2m + 1 vectors
#: on 200 modes of the two-link arm).
MODE_COPIES = 6


def _frame_entries(manipulator: Manipulator, theory: str, counts: tuple[int, ...]) -> int:
    """Entries of B outside the links' own elastic coordinates (their frames)."""
    per = 3 if theory == "timoshenko" else 4
    rows = per * (np.asarray(counts) * (2 if theory == "timoshenko" else 1) + 1)
    flexible = np.cumsum([not joint.is_rigid for joint in manipulator.joints])
    columns = per * np.arange(manipulator.n_links) + flexible
    return int(np.sum(rows * columns))


def _solve_bytes(manipulator: Manipulator, theory: str, counts: tuple[int, ...], modes: int) -> int:
    n_z = reduced_size(manipulator, theory=theory, elements=counts)
    basis = min(n_z, max(2 * modes + 1, 20))
    return int(
        BYTES_PER_ELEMENT[theory] * sum(counts)
        + BYTES_PER_FRAME_ENTRY * _frame_entries(manipulator, theory, counts)
        + 8 * n_z * (basis + MODE_COPIES * min(modes, n_z))
    )


def predicted_mesh(manipulator: Manipulator, *, theory: str, modes: int) -> tuple[int, ...]:
    """The default mesh (:func:`default_mesh`) as predicted without solving anything.

    The highest requested circular frequency omega_m solves the asymptotic mode count
    N(omega) = sum_i (k_i L_i + omega L_i / c_i) / pi = ``modes`` (bending and axial
    wavenumbers, :func:`link_wavenumbers`, each branch one mode per half wave), bisected on
    log omega; the mesh follows the default rule at omega_m. Within a factor of about 1.5
    of the default mesh (which the pre-solve's frequencies set): enough for a memory estimate.
    """
    lengths = np.array([link.length for link in manipulator.links])
    speeds = np.array([link.material.wave_speed for link in manipulator.links])

    def count(log_omega: float) -> float:
        omega = math.exp(log_omega)
        kl = link_wavenumbers(manipulator, theory=theory, omega=omega) * lengths
        return float(np.sum(kl + omega * lengths / speeds) / math.pi)

    lo, hi = math.log(1e-6), math.log(1e18)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if count(mid) < modes else (lo, mid)
    kl = link_wavenumbers(manipulator, theory=theory, omega=math.exp(hi)) * lengths
    wanted = np.ceil(MESH_FACTOR[theory] * kl) + MESH_MARGIN
    return tuple(int(n) for n in np.clip(wanted, MIN_ELEMENTS, MAX_ELEMENTS))


def memory_estimate(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    elements: int | Sequence[int] | None = None,
) -> int:
    """Estimated peak bytes of ``solve(manipulator, theory=..., modes=..., elements=...)``.

    The bytes the solve allocates beyond the interpreter with flexmodes and exudyn imported
    (the process's peak resident memory, VmHWM, minus that before the solve): for
    the larger of the mesh solved and the error estimate's second mesh, BYTES_PER_ELEMENT an
    element, BYTES_PER_FRAME_ENTRY an entry of the links' frames, and the Lanczos basis and
    MODE_COPIES copies of the modes (8 n_z (2 m + 1 + 6 m) bytes for n_z degrees of
    freedom and m modes), plus the modes the first keeps and BASE_BYTES. Without
    ``elements`` the default mesh is predicted (:func:`predicted_mesh`), so the estimate
    costs nothing and allocates nothing, and the pre-solve's mesh counts too. Checked
    against measured peaks within a factor of 2 either way (tests/fem/test_exudyn_memory.py);
    requests that :func:`solve` refuses (more modes than the model has) are estimated too.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli"}
    modes : int
        Number of lowest modes, >= 1.
    elements : int or sequence of int, optional
        As for :func:`solve`.

    Returns
    -------
    int
        Bytes.

    Raises
    ------
    SolverError, ValueError
        As :func:`solve` for the theory, ``modes`` and ``elements`` themselves.
    """
    check_modes(modes)
    _check_theory(theory)
    default = predicted_mesh(manipulator, theory=theory, modes=modes)
    counts = default if elements is None else _link_elements(elements, manipulator.n_links)
    resolved = all(n >= d - MESH_MARGIN for n, d in zip(counts, default, strict=True))
    second = tuple(max(n // 2, 1) for n in counts) if resolved else tuple(2 * n for n in counts)
    meshes = [counts, second]
    if elements is None:  # the pre-solve's, finer than the default mesh on many short links
        coarse = max(PRESOLVE_ELEMENTS, math.ceil(modes / manipulator.n_links))
        meshes.append((min(coarse, MAX_ELEMENTS),) * manipulator.n_links)
    # the solve keeps its modes while the second mesh is solved
    kept = 8 * reduced_size(manipulator, theory=theory, elements=counts) * modes
    return BASE_BYTES + kept + max(_solve_bytes(manipulator, theory, m, modes) for m in meshes)


#: Seconds a solve takes per reduced coordinate and Lanczos vector (ncv = max(2 m + 1, 20)),
#: the error estimate's second mesh included: 2.5 to 4 times the 0.9e-6 to 1.6e-6 measured on one
#: core of the 2-core reference machine (python -m benchmarks.memory, reports/memory/).
SECONDS_PER_COORDINATE_VECTOR = 4e-6
#: Seconds per element of the model building (exudyn items), both meshes: about twice the
#: 2.6e-3 measured on long chains with few modes, where it dominates.
SECONDS_PER_ELEMENT = 5e-3
#: Seconds of any solve.
BASE_SECONDS = 0.1


def time_estimate(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    elements: int | Sequence[int] | None = None,
) -> float:
    """Estimated wall time of :func:`solve` with these arguments on one core, seconds.

    From the predicted mesh (:func:`predicted_mesh` when ``elements`` is None) without
    building anything: the model's elements and the Lanczos iterations' cost (reduced
    coordinates times Lanczos vectors). An order of magnitude for refusing runaway requests
    before they start, not a prediction (upper values of the reference machine's times).

    Returns
    -------
    float
        Seconds.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> from fem.exudyn_model import time_estimate
    >>> for elements in (None, 10**4):  # the predicted mesh, ten thousand elements
    ...     t = time_estimate(arm, theory="euler-bernoulli", modes=10, elements=elements)
    ...     print(f"{t:.2g} s")
    0.67 s
    53 s
    """
    check_modes(modes)
    _check_theory(theory)
    default = predicted_mesh(manipulator, theory=theory, modes=modes)
    counts = default if elements is None else _link_elements(elements, manipulator.n_links)
    n = reduced_size(manipulator, theory=theory, elements=counts)
    ncv = max(2 * min(int(modes), n) + 1, 20)
    return (
        BASE_SECONDS
        + SECONDS_PER_ELEMENT * int(sum(counts))
        + SECONDS_PER_COORDINATE_VECTOR * n * ncv
    )


# --------------------------------------------------------------------------------------------
# The accuracy statement
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ErrorEstimate:
    """Estimated relative frequency error of each mode of one solve (:func:`estimate_error`).

    Attributes
    ----------
    frequency_error : ndarray, shape (m,)
        ``discretisation + rounding``; 0 for the rigid-body modes; NaN where the second
        mesh could not be solved.
    discretisation : ndarray, shape (m,)
        |omega - omega'| / omega over (r^4 - 1) (second mesh coarser by r) or times
        r^4 / (r^4 - 1) (finer by r), omega' of the second mesh paired by order.
    rounding : ndarray, shape (m,)
        Rounding noise of exudyn's stiffness entries, noise(omega^2) / (2 omega^2)
        (:class:`Modes`).
    elements : tuple of int
        Elements a link of the second mesh.
    ratio : float
        r: the smallest ratio of the two meshes' element counts on any link (>= 2).
    coarser : bool
        Whether the second mesh is the coarser one.
    elapsed_s : float
        Time of the second solve, s.
    """

    frequency_error: np.ndarray
    discretisation: np.ndarray
    rounding: np.ndarray
    elements: tuple[int, ...]
    ratio: float
    coarser: bool
    elapsed_s: float


def _second_mesh(
    manipulator: Manipulator, theory: str, elements: tuple[int, ...], omega: float, modes: int
) -> tuple[tuple[int, ...], float, bool]:
    """The mesh an error estimate compares with: half the elements a link where the mesh
    resolves the highest mode ``omega`` as the default mesh does (N_i >= C k_i L_i, so that
    half of it is still in the range of h^4 convergence) and the half mesh has ``modes``
    degrees of freedom; twice the elements otherwise (a coarse mesh's own error is estimated
    more reliably from a finer one than from a coarser one)."""
    lengths = np.array([link.length for link in manipulator.links])
    kl = link_wavenumbers(manipulator, theory=theory, omega=omega) * lengths
    resolved = bool(np.all(np.asarray(elements) >= MESH_FACTOR[theory] * kl))
    half = tuple(max(n // 2, 1) for n in elements)
    if (
        resolved
        and min(elements) >= 4
        and reduced_size(manipulator, theory=theory, elements=half) >= modes
    ):
        return half, min(n / h for n, h in zip(elements, half, strict=True)), True
    return tuple(2 * n for n in elements), 2.0, False


#: Up to this many second meshes are kept (a few floats each); a failed solve is not kept.
SECOND_MESH_CACHE_SIZE = 64


@pure_cache(maxsize=SECOND_MESH_CACHE_SIZE)
def _second_eigenvalues(
    manipulator: Manipulator, theory: str, elements: tuple[int, ...], modes: int
) -> np.ndarray:
    """The ``modes`` lowest eigenvalues of the model on the second mesh ``elements`` of an
    error estimate (:func:`estimate_error`), read-only; the same request again is answered
    from a cache (a pure function of its frozen inputs: a solve repeated, or the same arm in
    several studies, pays for the second mesh once)."""
    model = build(manipulator, theory=theory, elements=elements)
    found = _eigen(model, linearise(model), modes=modes, estimates=False)
    lam = np.array(found.eigenvalues, dtype=float)
    lam.flags.writeable = False
    return lam


def estimate_error(
    manipulator: Manipulator, *, theory: str, elements: Sequence[int], found: Modes
) -> ErrorEstimate:
    """Estimated relative frequency error of the modes ``found`` on the mesh ``elements``.

    The same model on a second mesh (:func:`_second_mesh`: half, or twice, the elements of
    every link), its frequencies paired with ``found``'s by order, the difference
    extrapolated at the order ORDER (Richardson) and taken relative to the finer mesh's
    frequency (docs/FORMULATION.md (X.3)); plus NOISE_FACTOR times the rounding noise of the
    stiffness and the rounding of the mass condensed on the pins (:class:`Modes`).
    Conservative where links are refined by different ratios (r is the smallest).
    """
    start = time.perf_counter()
    counts = _link_elements(elements, manipulator.n_links)
    modes = len(found.eigenvalues)
    lam = found.eigenvalues
    other, ratio, coarser = _second_mesh(
        manipulator, theory, counts, float(np.sqrt(lam[-1])), modes
    )
    elastic = lam > 0.0
    omega = np.sqrt(lam)
    gain = ratio**ORDER
    try:
        omega_2 = np.sqrt(_second_eigenvalues(manipulator, theory, other, modes))
        finer = omega if coarser else omega_2
        diff = np.abs(omega_2 - omega) / np.where(elastic & (finer > 0), finer, 1.0)
        discretisation = np.where(elastic, diff * (1.0 if coarser else gain) / (gain - 1.0), 0.0)
    except (SolverError, ValueError):
        discretisation = np.where(elastic, np.nan, 0.0)
    rounding = np.where(elastic, 0.5 * found.noise / np.where(elastic, lam, 1.0), 0.0)
    return ErrorEstimate(
        frequency_error=discretisation + NOISE_FACTOR * rounding + found.cancellation,
        discretisation=discretisation,
        rounding=rounding,
        elements=other,
        ratio=float(ratio),
        coarser=coarser,
        elapsed_s=time.perf_counter() - start,
    )


def _modes_text(modes: np.ndarray) -> str:
    first, last = int(modes[0]) + 1, int(modes[-1]) + 1
    if len(modes) == 1:
        return f"mode {first}"
    return f"modes {first}-{last}" if len(modes) == last - first + 1 else f"{len(modes)} modes"


@dataclass(frozen=True, eq=False)
class _Band:
    """One solve on one mesh, of which modes ``first`` (0-based) on make up the result."""

    first: int
    elements: tuple[int, ...]
    model: ExudynModel
    found: Modes
    estimate: ErrorEstimate
    u: np.ndarray
    v: np.ndarray
    fraction: np.ndarray
    times: dict[str, float]

    def take(self, first: int) -> _Band:
        """The same solve, its modes from ``first`` on making up the result."""
        return dataclasses.replace(self, first=first)

    def own(self, values: np.ndarray) -> np.ndarray:
        """The modes this band gives of per-mode ``values`` of its solve (first axis)."""
        return np.asarray(values)[self.first :]

    @property
    def count(self) -> int:
        """Number of modes this band gives."""
        return len(self.found.eigenvalues) - self.first


def _solve_band(
    manipulator: Manipulator, theory: str, modes: int, counts: tuple[int, ...]
) -> _Band:
    """The ``modes`` lowest modes on the mesh ``counts``, their error estimate and shapes."""
    t0 = time.perf_counter()
    model = build(manipulator, theory=theory, elements=counts)
    t1 = time.perf_counter()
    lin = linearise(model)
    t2 = time.perf_counter()
    found = eigen(model, lin, modes=modes)
    t3 = time.perf_counter()
    estimate = estimate_error(manipulator, theory=theory, elements=counts, found=found)
    t4 = time.perf_counter()
    q = found.relative.basis @ found.coordinates  # (station maps @ B) would fill as B does
    shape = (modes, manipulator.n_links, STATIONS_PER_LINK)
    u = np.asarray(model.station_u @ q).T.reshape(shape)
    v = np.asarray(model.station_v @ q).T.reshape(shape)
    del q
    t5 = time.perf_counter()
    fraction = axial_energy_fraction(model, lin, found)
    t6 = time.perf_counter()
    return _Band(
        first=0,
        elements=counts,
        model=model,
        found=found,
        estimate=estimate,
        u=u,
        v=v,
        fraction=fraction,
        times={
            "build": t1 - t0,
            "linearise": t2 - t1,
            "solve": t3 - t2 + t5 - t4,
            "estimate": t4 - t3,
            "axial_energy": t6 - t5,
        },
    )


def _noisy_prefix(band: _Band) -> int:
    """Number of lowest modes whose rounding noise takes more than half the promise, when
    the modes above them are clear of it (then worth a coarser mesh of their own)."""
    noisy = np.flatnonzero(NOISE_FACTOR * band.estimate.rounding > 0.5 * PROMISED_RTOL)
    count = int(noisy[-1]) + 1 if len(noisy) else 0
    return count if 0 < count < band.count else 0


def _accuracy(
    frequency_error: np.ndarray,
    rounding_dominates: np.ndarray,
    backward: np.ndarray,
    *,
    cancellation: np.ndarray,
    second: str,
    elements: tuple[int, ...],
    capped: bool,
) -> Accuracy:
    """The accuracy statement of a solve; warns (AccuracyWarning) where it exceeds the
    promise and refuses (SolverError) above the hard limits."""
    fe = frequency_error
    known = np.isfinite(fe)
    worst = int(np.nanargmax(fe)) if known.any() else 0
    growth = max(fe[worst] / (0.4 * PROMISED_RTOL), 1.0) if known.any() else 1.0
    needed = math.ceil(max(elements) * growth ** (1.0 / ORDER) * 1.2)
    if rounding_dominates[worst]:
        advice = (
            "the rounding of exudyn's stiffness dominates and grows with the mesh: use fewer "
            "elements a link, or the exact solver (--solver analytic)"
        )
    elif capped:
        advice = (
            f"the default mesh is capped at {MAX_ELEMENTS} elements a link: ask for fewer "
            "modes, or use the exact solver (--solver analytic)"
        )
    elif needed > MAX_ELEMENTS:
        advice = "use the exact solver (--solver analytic)"
    else:
        advice = (
            f"use more elements (about {needed} a link) or the exact solver (--solver analytic)"
        )
    refused = np.flatnonzero(fe > REFUSE_RTOL)
    if len(refused):
        k = int(refused[np.argmax(fe[refused])])
        raise SolverError(
            SOLVER,
            f"estimated frequency error {fe[k]:.1e} is above {REFUSE_RTOL:g}: the frequency "
            f"is not known to within its own size ({_modes_text(refused)}); {advice}",
            mode=k + 1,
        )
    broken = np.flatnonzero(backward > BACKWARD_ERROR_REFUSE)
    if len(broken):
        k = int(broken[np.argmax(backward[broken])])
        raise SolverError(
            SOLVER,
            f"backward error {backward[k]:.1e} of the eigen solution is above "
            f"{BACKWARD_ERROR_REFUSE:.1e}: it is not an eigenpair of the model "
            f"({_modes_text(broken)}); use the exact solver (--solver analytic)",
            mode=k + 1,
        )
    reasons: list[tuple[str, np.ndarray]] = []
    over = np.flatnonzero(fe > PROMISED_RTOL)
    if len(over):
        reasons.append(
            (
                f"estimated frequency error up to {fe[over].max():.1e} (from a second mesh "
                f"of {second}, extrapolated at order {ORDER:g}, and the rounding noise) "
                f"exceeds the promised {PROMISED_RTOL:.0e}; {advice}",
                over,
            )
        )
    unknown = np.flatnonzero(np.isnan(fe))
    if len(unknown):
        reasons.append(
            (
                f"no error estimate: the second mesh ({second}) could not be solved; "
                "compare with the exact solver (--solver analytic)",
                unknown,
            )
        )
    if cancellation.max() > CANCELLATION_WARN:
        elastic = np.flatnonzero(cancellation > 0.0)
        reasons.append(
            (
                f"the mass condensed on the pins loses up to {cancellation.max():.0e} of itself "
                "to cancellation (a light link whose own motion moves far heavier ones as a "
                "pin's rotation does), and the eigen solve spreads that to every elastic "
                "mode; use the exact solver (--solver analytic)",
                elastic,
            )
        )
    loose = np.flatnonzero(backward > BACKWARD_ERROR_WARN)
    if len(loose):
        reasons.append(
            (
                f"backward error up to {backward[loose].max():.1e} of the eigen solution "
                f"exceeds {BACKWARD_ERROR_WARN:.0e}: not a converged eigenpair; compare "
                "with the exact solver (--solver analytic)",
                loose,
            )
        )
    texts = []
    for reason, modes in reasons:
        warning = AccuracyWarning(SOLVER, reason, tuple(int(m) + 1 for m in modes))
        warnings.warn(warning, stacklevel=3)
        texts.append(str(warning))
    return Accuracy(
        promised=PROMISED_RTOL, frequency_error=fe, backward_error=backward, warnings=tuple(texts)
    )


# --------------------------------------------------------------------------------------------
# Solving
# --------------------------------------------------------------------------------------------

#: The default mesh re-solves the lowest modes on a coarser mesh of their own at most this
#: many times (each band's noisy modes are a prefix of it; in practice one band suffices).
MAX_BANDS = 4


def solve(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    elements: int | Sequence[int] | None = None,
) -> ModalResult:
    """Natural frequencies and mode shapes of ``manipulator`` from its exudyn model.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli"}
        ``"inextensible"`` is refused with a :class:`~flexmodes.errors.SolverError`.
    modes : int
        Number of lowest modes, >= 1.
    elements : int or sequence of int, optional
        Elements on every link (an integer) or on each link (``n_links`` integers), >= 1.
        The default, None, chooses them per link from the case (:func:`default_mesh`, aimed
        at frequencies within 1e-5 of converged). Where the mesh the highest mode needs
        would give the lowest ones more rounding noise than half that (slender Timoshenko
        links asked for many modes), the lowest modes come from a mesh of their own
        (``details["bands"]``).

    Returns
    -------
    ModalResult
        ``solver="exudyn"``; frequencies in Hz (a pin's rigid-body mode exactly 0.0), mode
        shapes at the common stations, the axial strain-energy share of each mode, the
        accuracy statement (``accuracy``: promised 1e-5, each mode's estimated error and
        backward error, module docstring "Accuracy"), and in ``details`` the mesh
        (``"elements"``: per link; ``"mesh"``: ``"adaptive"`` for the default, with the
        pre-solve's findings under ``"mesh_*"``, or ``"given"``), the second mesh of the
        error estimate (``"error_estimate"``), the model's sizes, timings (s), per-mode
        backward errors (``"residuals"``) and estimated rounding noise.

    Warns
    -----
    AccuracyWarning
        When an estimated frequency error exceeds 1e-5 or a backward error 1e-10 (the same
        text is in ``accuracy.warnings``).

    Raises
    ------
    SolverError
        For ``theory="inextensible"``, an estimated frequency error above 1 or a backward
        error above 1.5e-8 (the result means nothing), or a failed eigen solution.
    ValueError
        For an unknown theory; an :class:`~flexmodes.errors.OptionError` (a ValueError, exit
        status 2 on the command line) for a bad ``modes`` or ``elements``, or more modes than
        the model (at ``elements``, or at MAX_ELEMENTS a link) has.
    """
    check_modes(modes)
    _check_theory(theory)
    start = time.perf_counter()
    mesh_details: dict[str, object]
    mesh: Mesh | None = None
    if elements is None:
        mesh = default_mesh(manipulator, theory=theory, modes=modes)
        counts = mesh.elements
        mesh_details = {
            "mesh": "adaptive",
            "mesh_rule": (
                "N_i = clamp(ceil(C k_i L_i) + margin, lower, upper) with k_i the largest "
                "wavenumber of link i at the highest requested frequency of a pre-solve"
            ),
            "mesh_factor": MESH_FACTOR[theory],
            "mesh_margin": MESH_MARGIN,
            "mesh_bounds": [MIN_ELEMENTS, MAX_ELEMENTS],
            "mesh_wavenumbers": list(mesh.wavenumbers),
            "mesh_presolve_elements": mesh.presolve_elements,
            "mesh_presolve_omega": mesh.omega,
            "mesh_capped": mesh.capped,
        }
    else:
        counts = _link_elements(elements, manipulator.n_links)
        _check_fits(manipulator, theory, modes, counts)
        mesh_details = {"mesh": "given"}
    bands = [_solve_band(manipulator, theory, modes, counts)]
    while mesh is not None and len(bands) < MAX_BANDS and (low := _noisy_prefix(bands[0])):
        coarser = default_mesh(manipulator, theory=theory, modes=low).elements
        if sum(coarser) >= sum(bands[0].elements):
            break
        bands = [_solve_band(manipulator, theory, low, coarser), bands[0].take(low), *bands[1:]]
    found = bands[-1].found
    eigenvalues = np.concatenate([band.own(band.found.eigenvalues) for band in bands])
    order = np.argsort(eigenvalues, kind="stable")  # bands meet at near-equal frequencies

    def joined(values) -> np.ndarray:
        """Per-mode ``values(band)`` of every band, in the order of the frequencies."""
        return np.concatenate([band.own(values(band)) for band in bands])[order]

    eigenvalues = eigenvalues[order]
    estimate = bands[-1].estimate
    discretisation = joined(lambda b: b.estimate.discretisation)
    backward = joined(lambda b: b.found.residuals)
    accuracy = _accuracy(
        joined(lambda b: b.estimate.frequency_error),
        joined(lambda b: NOISE_FACTOR * b.estimate.rounding) > discretisation,
        backward,
        cancellation=joined(lambda b: b.found.cancellation),
        second=f"{'half' if estimate.coarser else 'twice'} the elements a link",
        elements=bands[-1].elements,
        capped=bool(mesh is not None and mesh.capped),
    )
    noise = joined(lambda b: b.found.noise)
    times = {key: sum(band.times[key] for band in bands) for key in bands[-1].times}
    if mesh is not None:
        times["mesh"] = mesh.elapsed_s
    model = bands[-1].model
    details = {
        "element_type": model.element_type,
        "elements": list(model.elements),
        **mesh_details,
        "nodes_per_link": [len(nodes) for nodes in model.link_nodes],
        "coordinates": model.n_coordinates,
        "constraints": model.n_constraints,
        "reduced_size": found.reduced_size,
        "rigid_body_modes": int(np.count_nonzero(eigenvalues == 0.0)),
        "basis_nnz": int(found.relative.basis.nnz),
        "eigen_solver": found.method,
        "residuals": backward.tolist(),
        # estimated rounding noise of each frequency, relative: noise(omega^2) / (2 omega^2)
        "frequency_noise": (0.5 * noise / np.where(eigenvalues > 0, eigenvalues, np.nan)).tolist(),
        "error_estimate": {
            "rule": (
                "|f - f'| / f of the same model on a second mesh, extrapolated at order "
                f"{ORDER:g}, plus {NOISE_FACTOR:g} times the rounding noise"
            ),
            "elements": list(estimate.elements),
            "ratio": estimate.ratio,
            "second_mesh": "coarser" if estimate.coarser else "finer",
            "discretisation": discretisation.tolist(),
        },
        "bands": [
            {
                "modes": [band.first + 1, band.first + band.count],
                "elements": list(band.elements),
            }
            for band in bands
        ],
        **{f"time_{key}_s": value for key, value in times.items()},
        "axial_energy": "z^T K_axial z / z^T K z, K_axial from a second exudyn model "
        "with bending, shear and joint stiffness set to zero",
    }
    return make_result(
        manipulator,
        solver=SOLVER,
        theory=theory,
        frequencies_hz=np.sqrt(eigenvalues) / (2.0 * math.pi),
        u_local=joined(lambda b: b.u),
        v_local=joined(lambda b: b.v),
        elapsed_s=time.perf_counter() - start,
        axial_energy_fraction=joined(lambda b: b.fraction),
        details=details,
        accuracy=accuracy,
    )


# --------------------------------------------------------------------------------------------
# Modal models: complete modes, internal forces, gains, a torque pulse in the time domain
# (docs/MODAL_MODELS.md)
# --------------------------------------------------------------------------------------------

#: Amplitude of the coordinate vectors at which exudyn's element outputs are read, as a
#: fraction of the arm's length: the outputs (rotation, N, T, M) are those of the nonlinear
#: elements, read at +- this amplitude and differenced centrally, which removes the quadratic
#: term: the nonlinearity left is O(amplitude^2) = 1e-10 relative, the rounding of strains of
#: that size (differences of positions of order 1) eps / 1e-5 = 2e-11.
_PROBE_AMPLITUDE = 1e-5


def _node_table(model: ExudynModel) -> list[tuple[str, np.ndarray, int]]:
    """(node type, reference coordinates, first ODE2 index) of every node with coordinates."""
    mbs = model.mbs
    out = []
    for n in range(mbs.systemData.NumberOfNodes()):
        node = mbs.GetNode(n)
        if node["nodeType"] == "PointGround":
            continue
        out.append(
            (
                node["nodeType"],
                np.asarray(node["referenceCoordinates"]),
                int(mbs.GetNodeODE2Index(n)),
            )
        )
    return out


def rigid_rotation(model: ExudynModel) -> np.ndarray:
    """The coordinates r of a unit rigid rotation of the whole model about O_1, shape (N,):
    (-Y, X) on every translation, 1 on every rotation coordinate, the slope vector turned by
    90 degrees, (-s_y, s_x), on every ANCF node."""
    r = np.zeros(model.n_coordinates)
    for kind, ref, i in _node_table(model):
        r[i], r[i + 1] = -ref[1], ref[0]
        if kind == "Point2DSlope1":
            r[i + 2], r[i + 3] = -ref[3], ref[2]
        else:
            r[i + 2] = 1.0
    return r


def _section_rotation_row(model: ExudynModel, link: int, end: int) -> np.ndarray:
    """Row of the linearised rotation of link ``link``'s (0-based) cross-section at its first
    (``end`` 0) or last (-1) node: the rotation coordinate (geometrically exact beam) or
    (-s, c) . d(slope) for the unit reference slope (c, s) (ANCF cable)."""
    row = np.zeros(model.n_coordinates)
    i = int(model.link_nodes[link][end])
    if model.theory == "timoshenko":
        row[i + 2] = 1.0
    else:
        phi = float(model.manipulator.absolute_angles[link])
        row[i + 2], row[i + 3] = -math.sin(phi), math.cos(phi)
    return row


def joint_rotation_row(model: ExudynModel, joint: int) -> np.ndarray:
    """Row of the relative rotation of joint ``joint`` (1-based), shape (N,); zero for a
    rigid joint."""
    if model.manipulator.joints[joint - 1].is_rigid:
        return np.zeros(model.n_coordinates)
    row = _section_rotation_row(model, joint - 1, 0)
    if joint > 1:
        row -= _section_rotation_row(model, joint - 2, -1)
    return row


def translation_rows(model: ExudynModel, point: int) -> np.ndarray:
    """Rows of the global translation of O_point (2 .. n + 1), shape (2, N)."""
    i = int(model.link_nodes[point - 2][-1])
    rows = np.zeros((2, model.n_coordinates))
    rows[0, i], rows[1, i + 1] = 1.0, 1.0
    return rows


def element_fields(model: ExudynModel, vectors: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Section rotation, N, T, M of coordinate vectors at abscissae of the links, read from
    exudyn's own elements (``Rotation``, ``ForceLocal``, ``TorqueLocal``), linearised by a
    central difference at +- :data:`_PROBE_AMPLITUDE`.

    Parameters
    ----------
    model : ExudynModel
    vectors : ndarray, shape (N, m)
    x : ndarray, shape (n, P)
        Abscissae on each link, m.

    Returns
    -------
    ndarray, shape (4, m, n, P)
        psi (rad), N (N), T (N; NaN for the ANCF cable, which has no shear), M (N m).
    """
    vectors = np.asarray(vectors, float)
    x = np.asarray(x, float)
    mbs = model.mbs
    out = np.full((4, vectors.shape[1], *x.shape), np.nan)
    cfg = exu.ConfigurationType.Current
    ovt = exu.OutputVariableType
    trans = np.abs(vectors[model.translation_indices.ravel()]).max(axis=0)
    amp = _PROBE_AMPLITUDE * model.manipulator.total_length / np.where(trans > 0, trans, 1.0)
    ge = model.theory == "timoshenko"
    for j in range(vectors.shape[1]):
        reads = []
        for sign in (1.0, -1.0):
            mbs.systemData.SetODE2Coordinates(sign * amp[j] * vectors[:, j], configuration=cfg)
            vals = np.empty((4, *x.shape))
            for i, beams in enumerate(model.link_elements):
                h = model.manipulator.links[i].length / len(beams)
                e = np.minimum((x[i] / h).astype(int), len(beams) - 1)
                local = x[i] - e * h - (0.5 * h if ge else 0.0)
                for p, (k, xl) in enumerate(zip(e, local, strict=True)):
                    obj, pos = int(beams[k]), [float(xl), 0.0, 0.0]
                    rot = mbs.GetObjectOutputBody(
                        obj, ovt.Rotation, localPosition=pos, configuration=cfg
                    )
                    force = mbs.GetObjectOutputBody(
                        obj, ovt.ForceLocal, localPosition=pos, configuration=cfg
                    )
                    torque = mbs.GetObjectOutputBody(
                        obj, ovt.TorqueLocal, localPosition=pos, configuration=cfg
                    )
                    if ge:
                        vals[:, i, p] = (rot[2], force[0], force[1], torque[2])
                    else:
                        vals[:, i, p] = (float(rot), float(force), np.nan, float(torque))
            reads.append(vals)
        out[:, j] = (reads[0] - reads[1]) / (2.0 * amp[j])
    mbs.systemData.SetODE2Coordinates(np.zeros(model.n_coordinates), configuration=cfg)
    return out


def _exudyn_modes(manipulator: Manipulator, theory: str, modes: int, elements):
    if elements is None:
        elements = default_mesh(manipulator, theory=theory, modes=modes).elements
    model = build(manipulator, theory=theory, elements=elements)
    lin = linearise(model)
    return model, lin, eigen(model, lin, modes=modes)


def modal_data(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    elements: int | Sequence[int] | None = None,
):
    """Complete mass-normalised modes of the exudyn model
    (:class:`flexmodes.modal.ModalData`); psi, N, T, M from exudyn's elements
    (:func:`element_fields`; T is NaN for the Euler-Bernoulli ANCF cable, which has no
    shear, and on links whose elements are longer than the section is deep)."""
    from flexmodes.modal import make_modal_data

    model, lin, found = _exudyn_modes(manipulator, theory, modes, elements)
    q = found.vectors
    n, p = manipulator.n_links, STATIONS_PER_LINK
    u = np.asarray(model.station_u @ q).T.reshape(modes, n, p)
    v = np.asarray(model.station_v @ q).T.reshape(modes, n, p)
    psi, nf, tf, mf = element_fields(model, q, stations(manipulator).x)
    # the geometrically exact beam's shear strain is O(h^2) in error where its elements are
    # longer than the section is deep, which swamps a slender link's small true shear strain
    # (measured: -1.84 times the exact shear at element mid-points of the L/h = 100
    # cantilever at 24 elements; 0.993 for L/h = 5): no shear force there
    long = [
        link.length / len(beams) > float(link.section.depth)
        for link, beams in zip(manipulator.links, model.link_elements, strict=True)
    ]
    tf[:, long] = np.nan
    rot = np.stack([joint_rotation_row(model, j + 1) @ q for j in range(n)], axis=1)
    r = rigid_rotation(model)
    mr = lin.mass @ r
    return make_modal_data(
        manipulator,
        solver=SOLVER,
        theory=theory,
        omega=np.sqrt(found.eigenvalues),
        u=u,
        v=v,
        psi=psi,
        axial_force=nf,
        shear_force=tf,
        bending_moment=mf,
        joint_rotation=rot,
        participation=q.T @ mr,
        rigid_inertia=float(r @ mr),
        details={"elements": list(model.elements), "element_type": model.element_type},
    )


def _input_vectors(model: ExudynModel, lin: LinearisedSystem, inputs: tuple) -> np.ndarray:
    cols = []
    for inp in inputs:
        name = type(inp).__name__
        if name == "JointTorque":
            cols.append(joint_rotation_row(model, inp.joint))
        elif name == "PointForce":
            cols.append(translation_rows(model, inp.point)[0 if inp.direction == "x" else 1])
        elif name == "BaseRotation":
            cols.append(-(lin.mass @ rigid_rotation(model)))
        else:
            raise ValueError(f"not an input: {inp!r}")
    return np.stack(cols, axis=1)


def _output_values(model: ExudynModel, vectors: np.ndarray, outputs: tuple) -> np.ndarray:
    man = model.manipulator
    out = np.zeros((vectors.shape[1], len(outputs)))
    for k, o in enumerate(outputs):
        name = type(o).__name__
        if name == "JointAngle":
            out[:, k] = joint_rotation_row(model, o.joint) @ vectors
        elif name == "PointMotion":
            out[:, k] = translation_rows(model, o.point)[0 if o.direction == "x" else 1] @ vectors
        elif name == "Strain":
            x = np.zeros((man.n_links, 1))
            x[o.link - 1, 0] = o.x
            _, nf, _, mf = element_fields(model, vectors, x)
            link = man.links[o.link - 1]
            out[:, k] = (
                nf[:, o.link - 1, 0] / link.ES - o.fibre_of(man) * mf[:, o.link - 1, 0] / link.EI
            )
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
    elements: int | Sequence[int] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """omega (N,), input gains (N, n_in), output gains (N, n_out) of the exudyn modes."""
    from flexmodes.modal import convention_signs

    model, lin, found = _exudyn_modes(manipulator, theory, modes, elements)
    n, p = manipulator.n_links, STATIONS_PER_LINK
    u = np.asarray(model.station_u @ found.vectors).T.reshape(modes, n, p)
    v = np.asarray(model.station_v @ found.vectors).T.reshape(modes, n, p)
    q = found.vectors * convention_signs(manipulator, u, v)[None, :]
    b = q.T @ _input_vectors(model, lin, inputs)
    return np.sqrt(found.eigenvalues), b, _output_values(model, q, outputs)


def static_response(
    manipulator: Manipulator,
    *,
    theory: str,
    inputs: tuple,
    outputs: tuple,
    omega: float,
    elements: int | Sequence[int] | None = None,
) -> np.ndarray:
    """The exudyn model's harmonic response at one frequency under its constraints,
    B (K_z - omega^2 B^T M B)^{-1} B^T f in the relative coordinates (:func:`relative_coordinates`),
    as outputs (n_out, n_in)."""
    if elements is None:
        elements = default_mesh(manipulator, theory=theory).elements
    model = build(manipulator, theory=theory, elements=elements)
    lin = linearise(model)
    relative = relative_coordinates(model)
    t = relative.basis
    a = sp.csc_matrix(_reduced_stiffness(lin, relative) - float(omega) ** 2 * (t.T @ lin.mass @ t))
    f = t.T @ _input_vectors(model, lin, inputs)
    x = t @ spla.splu(a).solve(np.asarray(f))
    return _output_values(model, np.asarray(x), outputs).T


@dataclass(frozen=True, eq=False)
class PulseResponse:
    """A simulated torque pulse and its spectrum.

    Attributes
    ----------
    time : ndarray, shape (s,)
        s.
    torque : ndarray, shape (s,)
        The applied torque, N m.
    output : ndarray, shape (s,)
        The output (joint angle, rad, or point displacement, m).
    frequency_hz : ndarray, shape (k,)
        The spectrum's frequencies, Hz (resolution 1 / duration).
    H : ndarray of complex, shape (k,)
        FRF estimate P_xy / P_xx (scipy.signal.csd and welch, one boxcar segment: the ratio of
        the spectra of output and input).
    psd : ndarray, shape (k,)
        Periodogram of the output (Hann window), whose peaks are the natural frequencies.
    peaks_hz : ndarray
        Frequencies of the periodogram's local maxima above 1e-6 of its largest, ascending.
    resolution_hz : float
        1 / duration.
    """

    time: np.ndarray
    torque: np.ndarray
    output: np.ndarray
    frequency_hz: np.ndarray
    H: np.ndarray
    psd: np.ndarray
    peaks_hz: np.ndarray
    resolution_hz: float


def torque_pulse_response(
    manipulator: Manipulator,
    *,
    joint: int,
    output,
    elements: int | Sequence[int],
    duration: float,
    step: float,
    pulse_width: float,
    amplitude: float,
) -> PulseResponse:
    """Simulate a half-sine torque pulse across elastic ``joint`` on the Timoshenko exudyn
    model (geometrically exact beams, trapezoidal rule: no numerical damping, energy kept)
    and estimate the frequency response from it with scipy.signal.

    Parameters
    ----------
    manipulator : Manipulator
    joint : int
        1-based, elastic (its two rotation coordinates take +- the torque).
    output : JointAngle or PointMotion (displacement)
    elements : int or sequence of int
    duration, step : float
        Simulated time and time step, s.
    pulse_width : float
        Duration of the half-sine, s: its spectrum is flat to within 10 % below
        0.3 / pulse_width.
    amplitude : float
        Peak torque, N m: small enough to stay linear (the exudyn elements are nonlinear).
    """
    import scipy.signal
    from exudyn.itemInterface import LoadCoordinate

    if manipulator.joints[joint - 1].is_rigid:
        raise ValueError(f"joint {joint} is rigid: a torque across it does no work")
    kinked = [
        i + 1
        for i, j in enumerate(manipulator.joints[1:], start=1)
        if j.is_rigid and j.angle_deg % 360.0 != 0.0
    ]
    if kinked:
        # the node shared by two links at a rigid joint keeps the first link's reference
        # rotation: the linearisation is exact, but exudyn's nonlinear dynamic residual is not
        # in equilibrium at the reference there (Newton diverges at the first step, measured
        # on the three-link arm at (45, 90) deg)
        raise ValueError(
            f"rigid joint(s) {kinked} between links at an angle: the time integration of the "
            "exudyn model needs them elastic (a stiffness) or straight (angle 0)"
        )
    model = build(manipulator, theory="timoshenko", elements=elements)
    mbs = model.mbs
    after = int(model.link_nodes[joint - 1][0])
    nodes = [(after, 1.0)]
    if joint > 1:
        nodes.append((int(model.link_nodes[joint - 2][-1]), -1.0))

    def pulse(t: float) -> float:
        return amplitude * math.sin(math.pi * t / pulse_width) if t < pulse_width else 0.0

    # loads on the rotation coordinates of the nodes on both sides of the joint
    mbs_nodes = {int(mbs.GetNodeODE2Index(n)): n for n in range(1, mbs.systemData.NumberOfNodes())}
    for coord, sign in nodes:
        marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs_nodes[coord], coordinate=2))
        mbs.AddLoad(
            LoadCoordinate(
                markerNumber=marker,
                load=0.0,
                loadUserFunction=lambda _mbs, t, _load, s=sign: s * pulse(t),
            )
        )
    mbs.Assemble()
    if type(output).__name__ == "JointAngle":
        row = joint_rotation_row(model, output.joint)
    else:
        row = translation_rows(model, output.point)[0 if output.direction == "x" else 1]
    steps = round(duration / step)
    record: list[float] = []

    def pre_step(_mbs, _t) -> bool:
        record.append(float(row @ _mbs.systemData.GetODE2Coordinates()))
        return True

    mbs.SetPreStepUserFunction(pre_step)
    settings = simulation_settings()
    settings.timeIntegration.endTime = steps * step
    settings.timeIntegration.numberOfSteps = steps
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.newton.useModifiedNewton = True
    settings.timeIntegration.adaptiveStep = False
    # the residual is a force: converged when below 1e-9 of the pulse (the default absolute
    # tolerance, 1e-10 N, is below the rounding of stiff links' elastic forces)
    settings.timeIntegration.newton.absoluteTolerance = 1e-9 * abs(amplitude)
    # and relative to the step's first residual 1e-6: the rounding of the stiff links' forces
    # leaves 5e-8 (the default 1e-8 is not reached); the spectrum needs far less
    settings.timeIntegration.newton.relativeTolerance = 1e-6
    settings.timeIntegration.generalizedAlpha.spectralRadius = 1.0
    settings.timeIntegration.generalizedAlpha.computeInitialAccelerations = True
    try:
        exu.SolveDynamic(mbs, settings, solverType=exu.DynamicSolverType.TrapezoidalIndex2)
    except exu.SolverError as exc:  # pragma: no cover - exudyn's own failure
        raise SolverError(SOLVER, f"the time integration failed: {exc}") from None
    y = np.asarray(record[:steps])
    t = step * np.arange(y.size)
    x = np.array([pulse(v) for v in t])
    fs = 1.0 / step
    f, pxy = scipy.signal.csd(x, y, fs=fs, window="boxcar", nperseg=y.size, detrend=False)
    _, pxx = scipy.signal.welch(x, fs=fs, window="boxcar", nperseg=y.size, detrend=False)
    _, psd = scipy.signal.periodogram(y, fs=fs, window="hann", detrend=False)
    idx, _ = scipy.signal.find_peaks(psd, height=1e-6 * psd.max())
    return PulseResponse(
        time=t,
        torque=x,
        output=y,
        frequency_hz=f,
        H=pxy / np.where(pxx > 0, pxx, np.inf),
        psd=psd,
        peaks_hz=f[idx],
        resolution_hz=1.0 / (y.size * step),
    )
