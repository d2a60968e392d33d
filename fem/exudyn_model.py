"""The manipulator as an exudyn flexible multibody system, linearised about its posture.

This is the only module of flexmodes that imports exudyn. :func:`build` turns a
:class:`~flexmodes.model.Manipulator` into an exudyn ``MainSystem``; :func:`solve` linearises
it (exudyn's ``ComputeLinearizedSystem``: mass matrix M, stiffness matrix K and the constraint
Jacobian C at the reference configuration), eliminates the constraints exactly and sparsely,
and computes the lowest natural frequencies and mode shapes with a shift-invert Lanczos solve.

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
Rigid ties are exact constraints (or a shared node), never penalty springs. A rigid joint of
the Timoshenko model shares the node of the two links (the element measures rotation relative
to the reference, so one node serves links at any angle); an elastic joint has a node on each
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

Eigen solution
--------------
Every constraint of these models ties a few coordinates linearly at the reference (one node's
translation to another's, one cross-section's rotation to another's) and is built with one
designated *dependent* coordinate. With C_d the columns of the constraint Jacobian at those
coordinates and C_i the rest, q_d = -C_d^{-1} C_i q_i, so the null-space basis
T = [I; -C_d^{-1} C_i] (rows permuted) is sparse and exact. The reduced problem
T^T K T x = omega^2 T^T M T x is solved by ``scipy.sparse.linalg.eigsh`` in shift-invert mode
with a shift below zero (a pin gives an exact zero eigenvalue), and the modes are refined by a
Rayleigh-Ritz step with the projections formed in extended precision.

Accuracy
--------
Both elements converge as h^4 in frequency. Their stiffness matrices are in absolute nodal
coordinates, so a nearly rigid mode's small strain energy is the difference of large terms:
the rounding of exudyn's K entries (not of the solve) then limits the accuracy of such a mode,
and it grows with the mesh (roughly like its square for the geometrically exact beam, whose
shear stiffness k G S / h is the largest entry). :class:`Modes` estimates it per mode
(``details["frequency_noise"]``, independent roundings of one ulp per entry): 1e-9 for the
three-link arm but 1e-6 to 2e-6 for the first mode of the slender two-link paper arm
(L/h = 833) with 50 to 70 Timoshenko elements a link. It is an underestimate (exudyn forms
some entries from larger intermediates): the measured error of that mode against the exact
solution scatters with the mesh up to 5 times it, to 6e-6 at 50 to 70 elements a link and
1.1e-5 at 112.

Default mesh
------------
One fixed mesh cannot serve every case: the slender cantilever's tenth mode needs some 130
quadratic elements, while the two-link arm's first mode loses accuracy to rounding with every
element added. Without ``elements``, :func:`solve` therefore meshes each link for the case
(:func:`default_mesh`): a coarse pre-solve (16 elements a link) gives the highest requested
frequency omega_m, and link i gets N_i = ceil(C k_i L_i) + 2 elements, k_i its largest
wavenumber at omega_m, within [8, 200]. The factor C (MESH_FACTOR) holds the truncation error
of every requested mode near 4e-6; the first 10 frequencies of every bundled case are then
within 1e-5 of the exact solver (largest measured 3.4e-6 Timoshenko, 3.7e-6 Euler-Bernoulli).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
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

from flexmodes.errors import SolverError
from flexmodes.model import STATIONS_PER_LINK, Manipulator, check_theory, stations
from flexmodes.results import ModalResult, make_result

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
#: about 4e-6 leaves room below the target without adding more of the rounding noise that
#: grows with the mesh (module docstring, "Accuracy").
MESH_FACTOR: dict[str, float] = {"timoshenko": 4.8, "euler-bernoulli": 3.6}
#: Elements added to every link: keeps links that carry little motion from being meshed by a
#: handful of elements whose shapes (and c (k h)^4 behaviour) are not yet asymptotic.
MESH_MARGIN = 2
#: Bounds of the default mesh per link. Below 8 elements a link's mode shapes at its 21
#: stations would come from a few polynomial pieces; above 200 exudyn's dense linearised
#: matrices (3 links: 3.6e3 coordinates, 0.1 GB each) and the geometrically exact beam's
#: rounding noise (module docstring) grow for little gain: a mode that would need more is
#: reported in ``details["mesh_capped"]``.
MIN_ELEMENTS = 8
MAX_ELEMENTS = 200
#: Elements a link of the coarse pre-solve that estimates the highest requested frequency
#: (at least ``modes / n_links``, so that many modes get a finer pre-solve; refined to
#: k L / PRESOLVE_RESOLUTION elements a link where a link's k L exceeds PRESOLVE_RESOLUTION
#: times its elements, at which the coarse frequency would be off by more than a few per cent).
PRESOLVE_ELEMENTS = 16
PRESOLVE_RESOLUTION = 2.0

#: Element names by theory, as reported in ``details``.
ELEMENT_TYPES: dict[str, str] = {
    "timoshenko": "ObjectBeamGeometricallyExact2D (3 nodes, quadratic)",
    "euler-bernoulli": "ObjectANCFCable2D (cubic Hermite)",
}

#: A constraint whose Jacobian, after elimination, leaves more than this relative residual
#: ||C T|| / ||C|| is not exact; elimination of single coordinates gives rounding only.
_NULLSPACE_TOL = 1e-12

#: A pin's zero eigenvalue comes out as the rounding of exudyn's K, accepted as exactly zero
#: up to this multiple of the norm-wise bound eps ||K||_1 ||q||^2 of the M-normalised mode q
#: (the entry-wise eps |q|^T |K| |q| is not a bound: exudyn forms small entries from large
#: intermediates, e.g. the cable's bending entries with rounding-level axial strain times
#: E S / h, and the pinned elbow of the two-link arm at theta_2 = 0 or 90 deg then comes out
#: at up to 8e3 times it). Measured |lambda| <= 0.09 of the norm-wise bound over pinned
#: shoulders, elbows and wrists of the bundled arms at 2 to 128 elements, both theories;
#: the bound is at most 3.1e-3 of the lowest elastic eigenvalue there.
_ZERO_EIGENVALUE_TOL = 1.0

#: Shift of the shift-invert solve, (rad/s)^2: below every eigenvalue (K is positive
#: semi-definite; a pin gives 0), so K - sigma M is positive definite, and no larger than the
#: lowest elastic eigenvalue of the bundled arms (the softest, the two-link paper arm, has
#: 1.8), so that the wanted eigenvalues 1 / (omega^2 - sigma) of the inverted operator stay
#: well separated; a softer arm only makes Lanczos take more steps.
_SHIFT = -1.0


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
    system_container : exudyn.SystemContainer
        Keeps the system alive; ``mbs`` belongs to it.
    mbs : exudyn.MainSystem
        Assembled.
    n_coordinates : int
        Number of ODE2 coordinates.
    n_constraints : int
        Number of algebraic equations (all holonomic, linear at the reference).
    dependent : ndarray of int, shape (n_constraints,)
        ODE2 index of the coordinate eliminated by each algebraic equation, in the order of
        the equations (the columns of exudyn's constraint Jacobian).
    link_nodes : tuple of ndarray of int
        For each link, the ODE2 index of the first coordinate of each of its beam nodes, in
        order along the link, shape (nodes_per_link,).
    link_elements : tuple of ndarray of int
        For each link, the exudyn object numbers of its beam elements, in order.
    link_node_x : tuple of ndarray
        Local abscissa of those nodes, m.
    translation_indices : ndarray of int, shape (N, 2)
        ODE2 indices of the global x and y displacement of every node that has coordinates
        (beam nodes and joint-body nodes): a rigid translation moves exactly these.
    station_u, station_v : scipy.sparse.csr_matrix, shape (n * STATIONS_PER_LINK, n_coordinates)
        Local axial (U) and transverse (V) displacement at the common stations, interpolated
        with each element's own shape functions, as linear maps of the coordinates.
    tip_index : ndarray of int, shape (2,)
        ODE2 indices of the global x and y displacement of the free end of the last link.
    """

    manipulator: Manipulator
    theory: str
    elements: tuple[int, ...]
    element_type: str
    system_container: exu.SystemContainer
    mbs: exu.MainSystem
    n_coordinates: int
    n_constraints: int
    dependent: np.ndarray
    link_nodes: tuple[np.ndarray, ...]
    link_elements: tuple[np.ndarray, ...]
    link_node_x: tuple[np.ndarray, ...]
    translation_indices: np.ndarray
    station_u: sp.csr_matrix
    station_v: sp.csr_matrix
    tip_index: np.ndarray


@dataclass(frozen=True, eq=False)
class LinearisedSystem:
    """The linearised model: M q'' + K q = C lambda, C^T q = 0.

    Attributes
    ----------
    mass, stiffness : scipy.sparse.csr_matrix, shape (N, N)
        Symmetric, in the model's ODE2 coordinates (kg, N/m and their rotational kin).
    constraints : scipy.sparse.csr_matrix, shape (n_constraints, N)
        The constraint Jacobian, one row per algebraic equation.
    """

    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    constraints: sp.csr_matrix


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
    raise ValueError(
        "elements must be an integer >= 1 (elements on every link) or a sequence of "
        f"{n_links} such integers (one per link); got {elements!r}"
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
    """The exudyn model of ``manipulator`` in its posture, assembled.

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
        For an unknown theory or a bad ``elements``.
    """
    return _build(manipulator, theory=theory, elements=elements, parts=_FULL)


class _Builder:
    """Adds the items of one model to ``mbs`` and keeps the bookkeeping (for _build only)."""

    def __init__(self, mbs: exu.MainSystem, manipulator: Manipulator, parts: _Parts) -> None:
        self.mbs = mbs
        self.manipulator = manipulator
        self.parts = parts
        self.ground_node = mbs.AddNode(NodePointGround())
        self.ground_marker = mbs.AddMarker(
            MarkerNodeCoordinate(nodeNumber=self.ground_node, coordinate=0)
        )
        self.ground_object = mbs.AddObject(ObjectGround())
        # (constraint object, node, local coordinate eliminated) of every algebraic equation
        self.eliminations: list[tuple[int, int, int]] = []
        self.moving_nodes: list[int] = []
        self.link_nodes: list[list[int]] = []
        self.link_elements: list[list[int]] = []
        self.link_x: list[np.ndarray] = []

    def node(self, item: NodeRigidBody2D | NodePoint2DSlope1) -> int:
        n = self.mbs.AddNode(item)
        self.moving_nodes.append(n)
        return n

    def coordinate_marker(self, node: int, coordinate: int) -> int:
        return self.mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))

    def tie(self, node_b: int, coordinate_b: int, node_a: int | None, coordinate_a: int) -> None:
        """q_b = q_a (q_b = 0 for ``node_a`` None), an exact constraint; q_b is eliminated."""
        mb = self.coordinate_marker(node_b, coordinate_b)
        ma = self.ground_marker if node_a is None else self.coordinate_marker(node_a, coordinate_a)
        obj = self.mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[mb, ma]))
        self.eliminations.append((obj, node_b, coordinate_b))

    def spring(self, marker_a: int, marker_b: int, stiffness: float) -> None:
        """A torsional spring k (q_b - q_a)^2 / 2 between two coordinate markers."""
        self.mbs.AddObject(
            ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[marker_a, marker_b], stiffness=stiffness, damping=0.0
            )
        )

    def hold(self, marker: int, node_b: int, coordinate_b: int) -> None:
        """Hold a relative-rotation marker at zero, an exact constraint eliminating the
        coordinate ``coordinate_b`` of ``node_b``."""
        obj = self.mbs.AddObject(
            ObjectConnectorCoordinate(markerNumbers=[marker, self.ground_marker])
        )
        self.eliminations.append((obj, node_b, coordinate_b))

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


def _slope_dependent(phi: float) -> int:
    """The slope coordinate (2 = x, 3 = y) that carries most of the rotation at angle phi.

    The linearised rotation of an ANCF cross-section is -sin(phi) d(r'_x) + cos(phi) d(r'_y);
    eliminating the component with the larger coefficient keeps C_d well conditioned.
    """
    return 3 if abs(math.cos(phi)) >= abs(math.sin(phi)) else 2


def _node_points(manipulator: Manipulator, index: int, per_link: int) -> np.ndarray:
    """Reference positions of ``per_link`` equally spaced nodes on link ``index``, m."""
    phi = float(manipulator.absolute_angles[index])
    x = np.linspace(0.0, manipulator.links[index].length, per_link)
    return manipulator.joint_positions[index] + x[:, None] * np.array(
        [math.cos(phi), math.sin(phi)]
    )


def _lengths(points: np.ndarray, step: int) -> np.ndarray:
    """Element lengths as the distances of the stored end nodes.

    Not L / elements: a mismatch of rounding size (about eps x / h) is an axial prestrain
    whose geometric stiffness shows in the rigid-like first modes of slender arms.
    """
    return np.hypot(*(points[step::step] - points[:-step:step]).T)


def _build_timoshenko(b: _Builder, elements: tuple[int, ...]) -> None:
    mbs, manipulator, parts = b.mbs, b.manipulator, b.parts
    end_node: int | None = None
    end_point = np.zeros(2)
    for i, link in enumerate(manipulator.links):
        phi = float(manipulator.absolute_angles[i])
        points = _node_points(manipulator, i, 2 * elements[i] + 1)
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
        beams = [
            mbs.AddObject(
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
            mbs.AddObject(
                ObjectRigidBody2D(
                    nodeNumber=nodes[-1], mass=link.tip_mass, inertia=link.tip_inertia
                )
            )
        end_node, end_point = nodes[-1], points[-1]
        b.link_nodes.append(nodes)
        b.link_elements.append(beams)
        b.link_x.append(np.linspace(0.0, link.length, 2 * elements[i] + 1))


def _joint_body(
    b: _Builder, point: np.ndarray, phi: float, cable: int, x: float, mass: float, inertia: float
) -> int:
    """A rigid body (``NodeRigidBody2D`` + ``ObjectRigidBody2D``) tied to a cable's
    cross-section at local ``x`` in position and rotation (3 exact constraints); returns its
    node. Carries a joint body, or is massless and only hands the cross-section's rotation to
    a spring as a plain coordinate."""
    node = b.node(NodeRigidBody2D(referenceCoordinates=[point[0], point[1], phi]))
    body = b.mbs.AddObject(ObjectRigidBody2D(nodeNumber=node, mass=mass, inertia=inertia))
    cable_nodes = b.mbs.GetObjectParameter(cable, "nodeNumbers")
    cable_node = int(cable_nodes[0] if x == 0.0 else cable_nodes[1])
    b.tie(node, 0, cable_node, 0)
    b.tie(node, 1, cable_node, 1)
    b.hold(b.relative_rotation(cable, x, body, 0.0), node, 2)
    return node


def _build_ancf(b: _Builder, elements: tuple[int, ...]) -> None:
    """Cables with rigid joints held by a constraint on the relative rotation of the two
    cross-sections; an elastic joint's spring acts between the rotation coordinates of two
    rigid bodies tied to the cross-sections (a spring on the relative-rotation marker itself
    would get a numerically differentiated stiffness, 1e-7 k in error, which a stiff joint
    turns into frequency errors of 1e-4)."""
    mbs, manipulator, parts = b.mbs, b.manipulator, b.parts
    n = manipulator.n_links
    end_body: int | None = None
    for i, link in enumerate(manipulator.links):
        phi = float(manipulator.absolute_angles[i])
        c, s = math.cos(phi), math.sin(phi)
        points = _node_points(manipulator, i, elements[i] + 1)
        # the reference slope is the unit tangent: any other length is an axial prestrain
        nodes = [b.node(NodePoint2DSlope1(referenceCoordinates=[p[0], p[1], c, s])) for p in points]
        lengths = _lengths(points, 1)
        cables = [
            mbs.AddObject(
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
                end_x = float(mbs.GetObjectParameter(end_cable, "length"))
                marker = b.relative_rotation(
                    end_cable, end_x, cables[0], manipulator.joints[i].angle
                )
            b.hold(marker, first, _slope_dependent(phi))
        else:
            start_body = _joint_body(b, points[0], phi, cables[0], 0.0, 0.0, 0.0)
            if k_joint > 0.0:
                before = b.ground_marker if i == 0 else b.coordinate_marker(end_body, 2)
                b.spring(before, b.coordinate_marker(start_body, 2), k_joint)
        # the body at the end of this link, on this link's side of the next joint; massless
        # when only the next joint's spring needs the end cross-section's rotation
        next_elastic = i + 1 < n and not manipulator.joints[i + 1].is_rigid
        end_body = None
        if link.tip_mass > 0.0 or link.tip_inertia > 0.0 or next_elastic:
            end_body = _joint_body(
                b, points[-1], phi, cables[-1], float(lengths[-1]), link.tip_mass, link.tip_inertia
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
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    b = _Builder(mbs, manipulator, parts)
    try:
        (_build_timoshenko if theory == "timoshenko" else _build_ancf)(b, elements)
        mbs.Assemble()
    except (RuntimeError, ValueError) as exc:  # exudyn's own checks of items and parameters
        raise SolverError(SOLVER, f"exudyn refused the model: {exc}") from None

    ode2 = {n: int(mbs.GetNodeODE2Index(n)) for n in b.moving_nodes}
    n_coordinates = int(mbs.systemData.ODE2Size())
    n_constraints = int(mbs.systemData.AEsize())
    if n_constraints != len(b.eliminations):  # pragma: no cover - a builder bug
        raise SolverError(
            SOLVER,
            f"the model has {n_constraints} algebraic equations but {len(b.eliminations)} "
            "were built with a dependent coordinate",
        )
    rows = [mbs.systemData.GetObjectLTGAE(obj)[0] for obj, _, _ in b.eliminations]
    dependent = np.empty(n_constraints, dtype=int)
    dependent[rows] = [ode2[node] + c for _, node, c in b.eliminations]
    link_index = tuple(np.array([ode2[n] for n in nodes], dtype=int) for nodes in b.link_nodes)
    su, sv = _station_maps(manipulator, theory, link_index, n_coordinates)
    last = link_index[-1][-1]
    return ExudynModel(
        manipulator=manipulator,
        theory=theory,
        elements=elements,
        element_type=ELEMENT_TYPES[theory],
        system_container=sc,
        mbs=mbs,
        n_coordinates=n_coordinates,
        n_constraints=n_constraints,
        dependent=dependent,
        link_nodes=link_index,
        link_elements=tuple(np.array(e, dtype=int) for e in b.link_elements),
        link_node_x=tuple(b.link_x),
        translation_indices=np.array([[ode2[n], ode2[n] + 1] for n in b.moving_nodes]),
        station_u=su,
        station_v=sv,
        tip_index=np.array([last, last + 1], dtype=int),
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
# Linearisation, constraint elimination, eigen solution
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


def linearise(model: ExudynModel) -> LinearisedSystem:
    """M, K and the constraint Jacobian of ``model`` at its reference configuration.

    exudyn's ``ComputeLinearizedSystem`` (M and K of the ODE2 equations, and C from the
    algebraic equations, with no projection); exudyn returns dense arrays, which are
    symmetrised where rounding leaves them unsymmetric and stored sparse.

    Returns
    -------
    LinearisedSystem
    """
    m, k, _damping, c = model.mbs.ComputeLinearizedSystem(
        simulation_settings(), projectIntoConstraintNullspace=False, returnConstraintJacobian=True
    )
    if model.n_constraints == 0:  # pragma: no cover - every manipulator is tied to ground
        c = np.zeros((model.n_coordinates, 0))
    mass = sp.csr_matrix(0.5 * (m + m.T))
    stiffness = sp.csr_matrix(0.5 * (k + k.T))
    return LinearisedSystem(
        mass=mass, stiffness=stiffness, constraints=sp.csr_matrix(np.asarray(c).T)
    )


def nullspace_basis(constraints: sp.spmatrix, dependent: np.ndarray) -> sp.csr_matrix:
    """Sparse basis T of the null space of ``constraints`` by elimination.

    Parameters
    ----------
    constraints : sparse matrix, shape (m, N)
        Constraint Jacobian C^T, one row per equation.
    dependent : ndarray of int, shape (m,)
        The coordinate each equation eliminates (distinct; C_d = C^T[:, dependent] must be
        nonsingular).

    Returns
    -------
    scipy.sparse.csr_matrix, shape (N, N - m)
        q = T q_i for the independent coordinates q_i (all but ``dependent``, ascending):
        identity on those, -C_d^{-1} C_i on the dependent ones.

    Raises
    ------
    SolverError
        If the elimination is not exact (C T is not zero to rounding).
    """
    ct = sp.csc_matrix(constraints)
    n = ct.shape[1]
    independent = np.setdiff1d(np.arange(n), dependent)
    if len(np.unique(dependent)) != len(dependent):
        raise SolverError(SOLVER, "two constraints eliminate the same coordinate")
    c_d = sp.csc_matrix(ct[:, dependent])
    c_i = sp.csc_matrix(ct[:, independent])
    if c_d.shape[0] == 0:
        return sp.identity(n, format="csr")
    solved = sp.csr_matrix(spla.spsolve(c_d, c_i))
    if solved.shape != c_i.shape:  # spsolve returns a vector for one column
        solved = sp.csr_matrix(solved.reshape(c_i.shape))
    n_i = len(independent)
    eye = sp.identity(n_i, format="csr")
    permute = sp.csr_matrix(
        (np.ones(n), (np.concatenate([independent, dependent]), np.arange(n))), shape=(n, n)
    )
    t = sp.csr_matrix(permute @ sp.vstack([eye, -solved], format="csr"))
    t.eliminate_zeros()
    residual = abs(ct @ t).max() if t.nnz else 0.0
    scale = abs(ct).max()
    if not residual <= _NULLSPACE_TOL * scale:
        raise SolverError(
            SOLVER,
            f"the constraint elimination is not exact: |C T| = {residual:.3e} against "
            f"|C| = {scale:.3e}",
        )
    return t


@dataclass(frozen=True, eq=False)
class Modes:
    """The lowest modes of a linearised exudyn model.

    Attributes
    ----------
    eigenvalues : ndarray, shape (m,)
        omega^2, (rad/s)^2, ascending; the rigid-body modes of pins exactly 0.
    vectors : ndarray, shape (N, m)
        Mode shapes in the model's ODE2 coordinates, M-orthonormal, satisfying C^T q = 0.
    residuals : ndarray, shape (m,)
        ||T^T (K q - omega^2 M q)|| / (||T^T K q|| + omega^2 ||T^T M q||) of each mode.
    rounding : ndarray, shape (m,)
        eps |q|^T |K| |q|, (rad/s)^2: the largest first-order change of each eigenvalue if
        every entry of exudyn's K were off by one rounding of itself (entries that exudyn forms
        from larger intermediates can be off by more).
    noise : ndarray, shape (m,)
        eps sqrt(sum_ij (K_ij q_i q_j)^2), (rad/s)^2: the same for independent roundings (an
        estimate; it matches the scatter of omega^2 between neighbouring meshes within a few
        times). It is large for the nearly rigid first modes of very slender arms, whose small
        strain energy is the difference of large terms: 1.4e-5 omega_1^2 for the two-link
        paper arm (L/h = 833) with 112 Timoshenko elements a link, growing like the square of
        the mesh.
    basis : scipy.sparse.csr_matrix, shape (N, N - n_constraints)
        The null-space basis T used.
    method : str
        How the eigenproblem was solved.
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    residuals: np.ndarray
    rounding: np.ndarray
    noise: np.ndarray
    basis: sp.csr_matrix
    method: str

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies sqrt(omega^2) / (2 pi), Hz, shape (m,)."""
        return np.sqrt(self.eigenvalues) / (2.0 * math.pi)

    @property
    def reduced_size(self) -> int:
        """Number of unknowns of the reduced problem, N - n_constraints."""
        return int(self.basis.shape[1])


def _rayleigh_ritz(lin: LinearisedSystem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh-Ritz refinement of the modes ``q`` (full coordinates, shape (N, m)).

    The Ritz values of the shift-invert Lanczos solve carry the rounding of the sparse LU of
    K - sigma M, whose condition number for slender links is 1e12 and more (a slender arm's
    first mode is a nearly rigid motion whose small strain energy is the difference of large
    terms), about 1e-5 relative on the lowest eigenvalue. The Rayleigh quotients of the
    computed vectors are accurate to the square of their error; forming Q^T K Q and Q^T M Q
    in extended precision (``numpy.longdouble``, 80-bit on x86) keeps the cancellation out,
    so the eigenvalues are then as accurate as exudyn's K and M themselves (measured scatter
    1e-7 to 1e-6 on the two-link arm at 32 to 128 elements, against 1e-6 to 4e-5 before).

    Returns
    -------
    values : ndarray, shape (m,)
        Eigenvalues of the projected pencil, ascending, (rad/s)^2.
    vectors : ndarray, shape (N, m)
        The rotated, M-orthonormal modes.
    """
    ql = q.astype(np.longdouble)
    k_small = np.asarray(ql.T @ (lin.stiffness.astype(np.longdouble) @ ql), dtype=float)
    m_small = np.asarray(ql.T @ (lin.mass.astype(np.longdouble) @ ql), dtype=float)
    values, rotation = scipy.linalg.eigh(0.5 * (k_small + k_small.T), 0.5 * (m_small + m_small.T))
    return values, q @ rotation


def eigen(model: ExudynModel, lin: LinearisedSystem, *, modes: int) -> Modes:
    """The ``modes`` lowest modes of the linearised ``model`` under its constraints.

    The constraints are eliminated exactly (:func:`nullspace_basis`); the reduced pencil
    T^T K T, T^T M T is solved by shift-invert ``eigsh`` below zero, and the modes refined by
    a Rayleigh-Ritz step in extended precision. The rigid-body eigenvalues of the pins
    (``manipulator.n_pins`` of them) are set to exactly 0 once checked to be rounding.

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
    SolverError
        If the model has fewer degrees of freedom than ``modes``, a pin's eigenvalue is not
        zero to rounding, an elastic eigenvalue is not positive, or ARPACK fails.
    """
    n_pins = model.manipulator.n_pins
    t = nullspace_basis(lin.constraints, model.dependent)
    k_r = sp.csc_matrix(t.T @ lin.stiffness @ t)
    m_r = sp.csc_matrix(t.T @ lin.mass @ t)
    k_r = sp.csc_matrix(0.5 * (k_r + k_r.T))
    m_r = sp.csc_matrix(0.5 * (m_r + m_r.T))
    size = k_r.shape[0]
    if modes > size:
        raise SolverError(
            SOLVER,
            f"{modes} modes asked but the model has only {size} degrees of freedom; "
            "use more elements",
        )
    if modes >= size - 1:
        # ARPACK needs k < N - 1; so few unknowns are no work for a dense solve
        _, x = scipy.linalg.eigh(k_r.toarray(), m_r.toarray(), subset_by_index=[0, modes - 1])
        method = "scipy.linalg.eigh (dense)"
    else:
        try:
            _, x = spla.eigsh(k_r, k=modes, M=m_r, sigma=_SHIFT, which="LM")
        except (spla.ArpackError, RuntimeError) as exc:
            raise SolverError(SOLVER, f"the shift-invert Lanczos solve failed: {exc}") from None
        method = f"scipy.sparse.linalg.eigsh (shift-invert, sigma = {_SHIFT} (rad/s)^2)"
    values, q = _rayleigh_ritz(lin, np.asarray(t @ x))
    # residual ||K q - lambda M q|| / (||K q|| + |lambda| ||M q||) of each mode, in the
    # null space of the constraints (T^T applied)
    kq = t.T @ (lin.stiffness @ q)
    mq = t.T @ (lin.mass @ q)
    num = np.linalg.norm(kq - mq * values, axis=0)
    den = np.linalg.norm(kq, axis=0) + np.abs(values) * np.linalg.norm(mq, axis=0)
    residuals = num / np.where(den > 0, den, 1.0)
    # first-order effect on each eigenvalue of a rounding of every entry of K by eps: worst
    # case and independent roundings
    eps = np.finfo(float).eps
    absq = np.abs(q)
    rounding = eps * np.einsum("ij,ij->j", absq, abs(lin.stiffness) @ absq)
    normwise = eps * abs(lin.stiffness).sum(axis=0).max() * np.einsum("ij,ij->j", q, q)
    k2 = lin.stiffness.multiply(lin.stiffness)
    noise = eps * np.sqrt(np.einsum("ij,ij->j", q**2, np.asarray(k2 @ q**2)))
    if n_pins:
        scale = _ZERO_EIGENVALUE_TOL * normwise[:n_pins]
        if np.any(np.abs(values[:n_pins]) > scale):
            raise SolverError(
                SOLVER,
                f"the {n_pins} rigid-body eigenvalue(s) of the pinned joint(s) are not zero "
                f"to rounding: {values[:n_pins]} (rad/s)^2 against a rounding bound of "
                f"{scale} (rad/s)^2",
                mode=1,
            )
        values[:n_pins] = 0.0
    bad = np.flatnonzero(values[n_pins:] <= 0.0)
    if len(bad):
        raise SolverError(
            SOLVER,
            f"non-positive eigenvalue {values[n_pins + bad[0]]:.3e} (rad/s)^2 of an elastic "
            "mode: the model is unstable or under-constrained",
            mode=int(n_pins + bad[0] + 1),
        )
    return Modes(
        eigenvalues=values,
        vectors=q,
        residuals=residuals,
        rounding=rounding,
        noise=noise,
        basis=t,
        method=method + ", Rayleigh-Ritz refined in extended precision",
    )


def axial_energy_fraction(model: ExudynModel, lin: LinearisedSystem, found: Modes) -> np.ndarray:
    """Axial share of each mode's strain energy, phi^T K_axial phi / phi^T K phi.

    K_axial is the stiffness of a second exudyn model built like ``model`` (the same items
    in the same order, so the same coordinates) with bending and shear stiffness and joint
    springs set to zero. At the unstressed straight reference the strain energy of both
    element types is the sum of an axial, a shear and a bending part with no coupling, so the
    quotient is the axial share.

    Returns
    -------
    ndarray, shape (m,)
        In [0, 1]; NaN for the rigid-body modes of pins.
    """
    axial = _build(
        model.manipulator, theory=model.theory, elements=model.elements, parts=_AXIAL_ONLY
    )
    k_axial = linearise(axial).stiffness
    q = found.vectors
    num = np.einsum("ij,ij->j", q, np.asarray(k_axial @ q))
    den = np.einsum("ij,ij->j", q, np.asarray(lin.stiffness @ q))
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
    D = omega^4 rho^2 I^2 (1 - a)^2 + 4 omega^2 rho S E I (docs/FORMULATION.md; real at
    every frequency, below and above the cut-off); axial omega / c, c = sqrt(E / rho).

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
    if theory == "timoshenko":
        rho_i = np.array([link.rhoI for link in links])
        a = np.array([link.E / (link.k * link.G) for link in links])
        disc = w2**2 * rho_i**2 * (1.0 - a) ** 2 + 4.0 * w2 * rho_s * ei
        bending = np.sqrt((w2 * rho_i * (1.0 + a) + np.sqrt(disc)) / (2.0 * ei))
    else:
        bending = (w2 * rho_s / ei) ** 0.25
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


def default_mesh(manipulator: Manipulator, *, theory: str = "timoshenko", modes: int = 10) -> Mesh:
    """The elements of each link that :func:`solve` uses when ``elements`` is not given.

    A coarse exudyn solve of the same model (PRESOLVE_ELEMENTS a link) gives the highest of
    the ``modes`` lowest natural frequencies, omega_m; each link gets
    N_i = clamp(ceil(C k_i L_i) + MESH_MARGIN, MIN_ELEMENTS, MAX_ELEMENTS), with k_i the
    largest wavenumber of link i at omega_m (:func:`link_wavenumbers`) and C = MESH_FACTOR of
    the theory. Every requested mode has frequency <= omega_m, hence wavenumbers <= k_i, and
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
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1; got {modes!r}")
    _check_theory(theory)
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
        at frequencies within 1e-5 of converged).

    Returns
    -------
    ModalResult
        ``solver="exudyn"``; frequencies in Hz (a pin's rigid-body mode exactly 0.0), mode
        shapes at the common stations, the axial strain-energy share of each mode, and in
        ``details`` the mesh (``"elements"``: per link; ``"mesh"``: ``"adaptive"`` for the
        default, with the pre-solve's findings under ``"mesh_*"``, or ``"given"``), the
        model's sizes, timings (s), per-mode residuals and estimated rounding noise.

    Raises
    ------
    SolverError
        For ``theory="inextensible"``, too few degrees of freedom for ``modes``, or a failed
        eigen solution.
    ValueError
        For an unknown theory, or a bad ``modes`` or ``elements``.
    """
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1; got {modes!r}")
    start = time.perf_counter()
    mesh_details: dict[str, object]
    if elements is None:
        mesh = default_mesh(manipulator, theory=theory, modes=modes)
        elements = mesh.elements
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
            "time_mesh_s": mesh.elapsed_s,
        }
    else:
        mesh_details = {"mesh": "given"}
    t_mesh = time.perf_counter()
    model = build(manipulator, theory=theory, elements=elements)
    t_build = time.perf_counter()
    lin = linearise(model)
    t_lin = time.perf_counter()
    eig = eigen(model, lin, modes=modes)
    q = eig.vectors
    u = np.asarray(model.station_u @ q).T.reshape(modes, manipulator.n_links, STATIONS_PER_LINK)
    v = np.asarray(model.station_v @ q).T.reshape(modes, manipulator.n_links, STATIONS_PER_LINK)
    t_solve = time.perf_counter()
    fraction = axial_energy_fraction(model, lin, eig)
    t_axial = time.perf_counter()
    details = {
        "element_type": model.element_type,
        "elements": list(model.elements),
        **mesh_details,
        "nodes_per_link": [len(nodes) for nodes in model.link_nodes],
        "coordinates": model.n_coordinates,
        "constraints": model.n_constraints,
        "reduced_size": eig.reduced_size,
        "nullspace_nnz": int(eig.basis.nnz),
        "eigen_solver": eig.method,
        "residuals": eig.residuals.tolist(),
        # estimated rounding noise of each frequency, relative: noise(omega^2) / (2 omega^2)
        "frequency_noise": (
            0.5 * eig.noise / np.where(eig.eigenvalues > 0, eig.eigenvalues, np.nan)
        ).tolist(),
        "time_build_s": t_build - t_mesh,
        "time_linearise_s": t_lin - t_build,
        "time_solve_s": t_solve - t_lin,
        "time_axial_energy_s": t_axial - t_solve,
        "axial_energy": "phi^T K_axial phi / phi^T K phi, K_axial from a second exudyn model "
        "with bending, shear and joint stiffness set to zero",
    }
    return make_result(
        manipulator,
        solver=SOLVER,
        theory=theory,
        frequencies_hz=eig.frequencies_hz,
        u_local=u,
        v_local=v,
        elapsed_s=time.perf_counter() - start,
        axial_energy_fraction=fraction,
        details=details,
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
    T (T^T (K - omega^2 M) T)^{-1} T^T f, as outputs (n_out, n_in)."""
    if elements is None:
        elements = default_mesh(manipulator, theory=theory).elements
    model = build(manipulator, theory=theory, elements=elements)
    lin = linearise(model)
    t = nullspace_basis(lin.constraints, model.dependent)
    a = sp.csc_matrix(t.T @ (lin.stiffness - float(omega) ** 2 * lin.mass) @ t)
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
