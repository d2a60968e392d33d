"""The manipulator model shared by every solver.

All inputs are immutable (frozen dataclasses); derived quantities are properties. A changed
posture or joint stiffness is a new object (:func:`dataclasses.replace`, or the helpers
:meth:`Manipulator.with_angles` and :meth:`Manipulator.with_joint_stiffness`).

Units are SI throughout: m, kg, s, Pa, kg/m^3, N m/rad, kg m^2. Angles are stored in degrees
(as in case files) and offered in radians by properties.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal, get_args

import numpy as np

from flexmodes.errors import OptionError
from flexmodes.text import joint_angles_text

Theory = Literal["timoshenko", "euler-bernoulli", "inextensible"]
#: The theories, in the order of :data:`Theory`.
THEORIES: tuple[Theory, ...] = get_args(Theory)

#: Stations per link at which every solver samples its mode shapes (both ends included).
STATIONS_PER_LINK = 21


def _require_positive(owner: str, name: str, value: object) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


def _require_nonnegative(owner: str, name: str, value: object) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{owner}.{name} must be a finite number >= 0, got {value!r}")


def check_theory(theory: str) -> Theory:
    """Return ``theory`` if it is one of :data:`THEORIES`, else raise ``ValueError``."""
    if theory not in THEORIES:
        raise ValueError(f"theory must be one of {', '.join(THEORIES)}; got {theory!r}")
    return theory


def check_modes(modes: int) -> int:
    """Return ``modes`` as an int if it is an integer >= 1 (a Python or numpy integer, not a
    bool), else raise :class:`~flexmodes.errors.OptionError` (a ``ValueError``): the one
    check of a mode count for every solver.

    Examples
    --------
    >>> check_modes(3)
    3
    >>> check_modes(np.int64(2))
    2
    """
    if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 1:
        raise OptionError("modes", repr(modes), "an integer >= 1")
    return int(modes)


def reduce_deg(angle_deg: float) -> float:
    """``angle_deg`` reduced modulo 360 degrees into (-360, 360), the sign kept.

    :func:`math.fmod` of two floats is exact, so ``reduce_deg(1e20)`` is exactly 280.0
    (1e20 = 277777777777777777 * 360 + 280), where converting 1e20 degrees to radians first
    and reducing modulo 2 pi loses every digit. A negative zero becomes 0.0.
    """
    return math.fmod(float(angle_deg), 360.0) + 0.0


# --------------------------------------------------------------------------------------------
# Material
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """Homogeneous, isotropic, linearly elastic material.

    Give exactly one of ``poisson_ratio`` and ``shear_modulus``; the other is derived from
    G = E / (2 (1 + nu)).

    Parameters
    ----------
    youngs_modulus : float
        E, Pa.
    density : float
        rho, kg/m^3.
    poisson_ratio : float, optional
        nu, in (-1, 0.5).
    shear_modulus : float, optional
        G, Pa.
    """

    youngs_modulus: float
    density: float
    poisson_ratio: float | None = None
    shear_modulus: float | None = None

    def __post_init__(self) -> None:
        _require_positive("Material", "youngs_modulus", self.youngs_modulus)
        _require_positive("Material", "density", self.density)
        if (self.poisson_ratio is None) == (self.shear_modulus is None):
            raise ValueError(
                "Material needs exactly one of poisson_ratio and shear_modulus; got "
                f"poisson_ratio={self.poisson_ratio!r}, shear_modulus={self.shear_modulus!r}"
            )
        if self.poisson_ratio is not None:
            nu = self.poisson_ratio
            if not (isinstance(nu, int | float) and math.isfinite(nu) and -1.0 < nu < 0.5):
                raise ValueError(f"Material.poisson_ratio must lie in (-1, 0.5), got {nu!r}")
        else:
            _require_positive("Material", "shear_modulus", self.shear_modulus)

    @property
    def G(self) -> float:
        """Shear modulus G, Pa."""
        if self.shear_modulus is not None:
            return float(self.shear_modulus)
        assert self.poisson_ratio is not None  # __post_init__: exactly one of the two is set
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def nu(self) -> float:
        """Poisson's ratio (derived from E and G when G was given)."""
        if self.poisson_ratio is not None:
            return float(self.poisson_ratio)
        assert self.shear_modulus is not None  # __post_init__: exactly one of the two is set
        return self.youngs_modulus / (2.0 * self.shear_modulus) - 1.0

    @property
    def wave_speed(self) -> float:
        """Bar wave speed c = sqrt(E / rho), m/s."""
        return math.sqrt(self.youngs_modulus / self.density)


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


def cowper_rectangle(nu: float) -> float:
    """Cowper (1966) shear coefficient of a solid rectangle: 10(1+nu)/(12+11nu),
    docs/FORMULATION.md (V.1)."""
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


def cowper_circle(nu: float) -> float:
    """Cowper (1966) shear coefficient of a solid circle: 6(1+nu)/(7+6nu),
    docs/FORMULATION.md (V.1)."""
    return 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)


def cowper_tube(nu: float, m: float) -> float:
    """Cowper (1966) shear coefficient of a hollow circle, m = inner / outer diameter.

    k = 6(1+nu)(1+m^2)^2 / ((7+6nu)(1+m^2)^2 + (20+12nu) m^2). m = 0 is the solid circle;
    m -> 1 the thin-walled tube 2(1+nu)/(4+3nu) (docs/FORMULATION.md (V.1)).
    """
    p = (1.0 + m * m) ** 2
    return 6.0 * (1.0 + nu) * p / ((7.0 + 6.0 * nu) * p + (20.0 + 12.0 * nu) * m * m)


def cowper_box(nu: float, m: float, n: float) -> float:
    """Cowper (1966) shear coefficient of a thin-walled box section.

    k = 10(1+nu)(1+3m)^2 / [(12+72m+150m^2+90m^3) + nu(11+66m+135m^2+90m^3)
        + 10 n^2 ((3+nu) m + 3 m^2)],

    with m = b t_f / (h t_w) and n = b / h on the centre-line dimensions (b the flange width,
    out of plane; h the web depth, in the plane of bending). m = n = 1 is the thin square tube,
    20(1+nu)/(48+39nu); m -> 0 the rectangle, 10(1+nu)/(12+11nu) (docs/FORMULATION.md (V.1)).
    """
    num = 10.0 * (1.0 + nu) * (1.0 + 3.0 * m) ** 2
    den = (
        (12.0 + 72.0 * m + 150.0 * m**2 + 90.0 * m**3)
        + nu * (11.0 + 66.0 * m + 135.0 * m**2 + 90.0 * m**3)
        + 10.0 * n**2 * ((3.0 + nu) * m + 3.0 * m**2)
    )
    return num / den


@dataclass(frozen=True)
class Rectangle:
    """Solid rectangle: ``width`` b out of the plane of motion, ``thickness`` h in it (m)."""

    width: float
    thickness: float
    shear_coefficient: float | None = None
    shape: str = field(default="rectangle", init=False, repr=False)

    def __post_init__(self) -> None:
        _require_positive("Rectangle", "width", self.width)
        _require_positive("Rectangle", "thickness", self.thickness)
        _check_shear_coefficient("Rectangle", self.shear_coefficient)

    @property
    def area(self) -> float:
        """A = b h, m^2."""
        return self.width * self.thickness

    @property
    def second_moment(self) -> float:
        """I = b h^3 / 12 about the out-of-plane axis, m^4."""
        return self.width * self.thickness**3 / 12.0

    @property
    def depth(self) -> float:
        """In-plane depth h used for slenderness L/h, m."""
        return self.thickness

    def cowper(self, nu: float) -> float:
        """Cowper's shear coefficient for Poisson ratio ``nu``."""
        return cowper_rectangle(nu)

    def thickened(self, factor: float) -> Rectangle:
        """The same section with its in-plane thickness multiplied by ``factor``."""
        return replace(self, thickness=self.thickness * factor)


@dataclass(frozen=True)
class Box:
    """Hollow rectangle with a uniform wall.

    ``width`` b (out of plane) and ``thickness`` h (in plane) are outer dimensions, ``wall`` t
    the wall thickness, all in m; t < min(b, h) / 2.
    """

    width: float
    thickness: float
    wall: float
    shear_coefficient: float | None = None
    shape: str = field(default="box", init=False, repr=False)

    def __post_init__(self) -> None:
        _require_positive("Box", "width", self.width)
        _require_positive("Box", "thickness", self.thickness)
        _require_positive("Box", "wall", self.wall)
        if not self.wall < 0.5 * min(self.width, self.thickness):
            raise ValueError(
                f"Box.wall must be < half the smaller outer size "
                f"({0.5 * min(self.width, self.thickness)!r} m), got {self.wall!r}"
            )
        _check_shear_coefficient("Box", self.shear_coefficient)

    @property
    def area(self) -> float:
        """A = b h - (b - 2t)(h - 2t), m^2."""
        t = self.wall
        return self.width * self.thickness - (self.width - 2 * t) * (self.thickness - 2 * t)

    @property
    def second_moment(self) -> float:
        """I = (b h^3 - (b - 2t)(h - 2t)^3) / 12, m^4."""
        t = self.wall
        b, h = self.width, self.thickness
        return (b * h**3 - (b - 2 * t) * (h - 2 * t) ** 3) / 12.0

    @property
    def depth(self) -> float:
        """In-plane depth h used for slenderness L/h, m."""
        return self.thickness

    def cowper(self, nu: float) -> float:
        """Cowper's thin-walled box coefficient on the centre-line dimensions."""
        b = self.width - self.wall
        h = self.thickness - self.wall
        return cowper_box(nu, m=b / h, n=b / h)

    def thickened(self, factor: float) -> Box:
        """The same section with its in-plane outer thickness multiplied by ``factor``."""
        return replace(self, thickness=self.thickness * factor)


@dataclass(frozen=True)
class Circle:
    """Solid circle of ``diameter`` d, m."""

    diameter: float
    shear_coefficient: float | None = None
    shape: str = field(default="circle", init=False, repr=False)

    def __post_init__(self) -> None:
        _require_positive("Circle", "diameter", self.diameter)
        _check_shear_coefficient("Circle", self.shear_coefficient)

    @property
    def area(self) -> float:
        """A = pi d^2 / 4, m^2."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def second_moment(self) -> float:
        """I = pi d^4 / 64, m^4."""
        return math.pi * self.diameter**4 / 64.0

    @property
    def depth(self) -> float:
        """In-plane depth d used for slenderness L/d, m."""
        return self.diameter

    def cowper(self, nu: float) -> float:
        """Cowper's shear coefficient for Poisson ratio ``nu``."""
        return cowper_circle(nu)

    def thickened(self, factor: float) -> Circle:
        """The same section with its diameter multiplied by ``factor``."""
        return replace(self, diameter=self.diameter * factor)


@dataclass(frozen=True)
class Tube:
    """Hollow circle: outer ``diameter`` d and ``wall`` t (t < d / 2), m."""

    diameter: float
    wall: float
    shear_coefficient: float | None = None
    shape: str = field(default="tube", init=False, repr=False)

    def __post_init__(self) -> None:
        _require_positive("Tube", "diameter", self.diameter)
        _require_positive("Tube", "wall", self.wall)
        if not self.wall < 0.5 * self.diameter:
            raise ValueError(
                f"Tube.wall must be < half the outer diameter ({0.5 * self.diameter!r} m), "
                f"got {self.wall!r}"
            )
        _check_shear_coefficient("Tube", self.shear_coefficient)

    @property
    def inner_diameter(self) -> float:
        """d - 2 t, m."""
        return self.diameter - 2.0 * self.wall

    @property
    def area(self) -> float:
        """A = pi (d^2 - d_i^2) / 4, m^2."""
        return math.pi * (self.diameter**2 - self.inner_diameter**2) / 4.0

    @property
    def second_moment(self) -> float:
        """I = pi (d^4 - d_i^4) / 64, m^4."""
        return math.pi * (self.diameter**4 - self.inner_diameter**4) / 64.0

    @property
    def depth(self) -> float:
        """In-plane depth d used for slenderness L/d, m."""
        return self.diameter

    def cowper(self, nu: float) -> float:
        """Cowper's hollow-circle coefficient with m = inner / outer diameter."""
        return cowper_tube(nu, self.inner_diameter / self.diameter)

    def thickened(self, factor: float) -> Tube:
        """Outer diameter and wall both multiplied by ``factor`` (a similar section)."""
        return replace(self, diameter=self.diameter * factor, wall=self.wall * factor)


@dataclass(frozen=True)
class Custom:
    """A section given by its ``area`` (m^2) and ``second_moment`` (m^4).

    ``shear_coefficient`` is required for the Timoshenko theory; ``depth`` (m, optional) is
    used only to report a slenderness; without it the radius-of-gyration depth sqrt(12 I / A)
    is used.
    """

    area: float
    second_moment: float
    shear_coefficient: float | None = None
    depth_hint: float | None = None
    shape: str = field(default="custom", init=False, repr=False)

    def __post_init__(self) -> None:
        _require_positive("Custom", "area", self.area)
        _require_positive("Custom", "second_moment", self.second_moment)
        _check_shear_coefficient("Custom", self.shear_coefficient)
        if self.depth_hint is not None:
            _require_positive("Custom", "depth_hint", self.depth_hint)

    @property
    def depth(self) -> float:
        """The depth given, or the equivalent rectangle depth sqrt(12 I / A), m."""
        if self.depth_hint is not None:
            return float(self.depth_hint)
        return math.sqrt(12.0 * self.second_moment / self.area)

    def cowper(self, nu: float) -> float:
        """A custom section has no Cowper value: it must give ``shear_coefficient``."""
        raise ValueError(
            "a custom section has no Cowper shear coefficient; give shear_coefficient "
            "(a number in (0, 1]) in the section or the link"
        )

    def thickened(self, factor: float) -> Custom:
        """Scale as a rectangle of fixed width: A by ``factor``, I by ``factor``^3."""
        return replace(
            self,
            area=self.area * factor,
            second_moment=self.second_moment * factor**3,
            depth_hint=None if self.depth_hint is None else self.depth_hint * factor,
        )


Section = Rectangle | Box | Circle | Tube | Custom
SECTION_SHAPES: tuple[str, ...] = ("rectangle", "box", "circle", "tube", "custom")


def _check_shear_coefficient(owner: str, k: float | None) -> None:
    if k is None:
        return
    if not (isinstance(k, int | float) and math.isfinite(k) and 0.0 < k <= 1.0):
        raise ValueError(f"{owner}.shear_coefficient must lie in (0, 1], got {k!r}")


# --------------------------------------------------------------------------------------------
# Link, joint, manipulator
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Link:
    """A straight uniform link with the rigid body fixed to its distal end.

    Parameters
    ----------
    length : float
        L, m.
    material : Material
    section : Section
    tip_mass : float
        M, kg, of the body at x = L (a joint motor, or the payload of the last link).
    tip_inertia : float
        J, kg m^2, of that body about the out-of-plane axis.
    shear_coefficient : float, optional
        k in (0, 1]; overrides the section's value and Cowper's.
    """

    length: float
    material: Material
    section: Section
    tip_mass: float = 0.0
    tip_inertia: float = 0.0
    shear_coefficient: float | None = None

    def __post_init__(self) -> None:
        _require_positive("Link", "length", self.length)
        _require_nonnegative("Link", "tip_mass", self.tip_mass)
        _require_nonnegative("Link", "tip_inertia", self.tip_inertia)
        _check_shear_coefficient("Link", self.shear_coefficient)

    # geometry and stiffness ------------------------------------------------------------------
    @property
    def area(self) -> float:
        """S, m^2."""
        return float(self.section.area)

    @property
    def second_moment(self) -> float:
        """I, m^4."""
        return float(self.section.second_moment)

    @property
    def E(self) -> float:
        """Young's modulus, Pa."""
        return float(self.material.youngs_modulus)

    @property
    def G(self) -> float:
        """Shear modulus, Pa."""
        return self.material.G

    @property
    def rho(self) -> float:
        """Density, kg/m^3."""
        return float(self.material.density)

    @property
    def k(self) -> float:
        """Shear coefficient: the link's, else the section's, else Cowper's for the shape."""
        if self.shear_coefficient is not None:
            return float(self.shear_coefficient)
        if self.section.shear_coefficient is not None:
            return float(self.section.shear_coefficient)
        return float(self.section.cowper(self.material.nu))

    @property
    def has_shear_coefficient(self) -> bool:
        """Whether k is defined (a custom section without one has none)."""
        return not (
            self.shear_coefficient is None
            and self.section.shear_coefficient is None
            and isinstance(self.section, Custom)
        )

    @property
    def rhoS(self) -> float:
        """Mass per length rho S, kg/m."""
        return self.rho * self.area

    @property
    def rhoI(self) -> float:
        """Rotary inertia per length rho I, kg m."""
        return self.rho * self.second_moment

    @property
    def EI(self) -> float:
        """Bending stiffness, N m^2."""
        return self.E * self.second_moment

    @property
    def ES(self) -> float:
        """Axial stiffness, N."""
        return self.E * self.area

    @property
    def kGS(self) -> float:
        """Shear stiffness k G S, N."""
        return self.k * self.G * self.area

    @property
    def mass(self) -> float:
        """Mass of the link itself (without its tip body), kg."""
        return self.rhoS * self.length

    @property
    def slenderness(self) -> float:
        """L / h with h the in-plane depth of the section."""
        return self.length / float(self.section.depth)

    @property
    def cutoff_omega(self) -> float:
        """Timoshenko cut-off omega_c = sqrt(k G S / (rho I)), rad/s."""
        return math.sqrt(self.kGS / self.rhoI)

    def thickened(self, factor: float) -> Link:
        """The link with its in-plane section thickness multiplied by ``factor``."""
        return replace(self, section=self.section.thickened(factor))


@dataclass(frozen=True)
class Joint:
    """A blocked joint: its angle and its torsional stiffness.

    Parameters
    ----------
    angle_deg : float
        theta_i, degrees, from the axis of link i-1 (the global X0 axis for i = 1) to the axis
        of link i, counter-clockwise positive. Stored reduced modulo 360 (:func:`reduce_deg`:
        exact, the sign kept, so that -90 and 270 stay as given and 370 becomes 10), so that
        every solver sees the same posture however large the number given.
    stiffness : float or None
        k_T >= 0, N m/rad; ``None`` is a rigid joint; 0 a pin.
    """

    angle_deg: float = 0.0
    stiffness: float | None = None

    def __post_init__(self) -> None:
        a = self.angle_deg
        if isinstance(a, bool) or not (isinstance(a, int | float) and math.isfinite(a)):
            raise ValueError(f"Joint.angle_deg must be a finite number, got {a!r}")
        object.__setattr__(self, "angle_deg", reduce_deg(a))
        if self.stiffness is not None:
            _require_nonnegative("Joint", "stiffness", self.stiffness)

    @property
    def is_rigid(self) -> bool:
        """True for a rigid joint."""
        return self.stiffness is None

    @property
    def is_pin(self) -> bool:
        """True for an elastic joint of stiffness 0."""
        return self.stiffness is not None and self.stiffness == 0.0

    @property
    def angle(self) -> float:
        """theta_i in radians (reduced modulo 360 degrees first)."""
        return math.radians(reduce_deg(self.angle_deg))


@dataclass(frozen=True)
class Manipulator:
    """A planar serial chain: links[i] is link i+1, joints[i] is joint i+1 (joints[0] the
    shoulder, tying link 1 to the ground).

    Examples
    --------
    Two steel links, an elastic elbow at 45 degrees, a motor at the elbow and a payload:

    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> strip = Rectangle(width=0.02, thickness=0.01)
    >>> arm = Manipulator(
    ...     name="two links",
    ...     links=(
    ...         Link(length=0.5, material=steel, section=strip, tip_mass=0.3, tip_inertia=1e-4),
    ...         Link(length=0.4, material=steel, section=strip, tip_mass=0.1),
    ...     ),
    ...     joints=(Joint(), Joint(angle_deg=45.0, stiffness=500.0)),
    ... )
    >>> arm.n_links, arm.angles_deg
    (2, (0.0, 45.0))
    >>> arm.with_joint_stiffness(2, None).joints[1].stiffness is None  # now rigid
    True
    """

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "joints", tuple(self.joints))
        if len(self.links) == 0:
            raise ValueError("Manipulator needs at least one link, got none")
        if len(self.joints) != len(self.links):
            raise ValueError(
                f"Manipulator needs one joint per link: {len(self.links)} links but "
                f"{len(self.joints)} joints"
            )

    @property
    def n_links(self) -> int:
        """Number of links n."""
        return len(self.links)

    @property
    def angles_deg(self) -> tuple[float, ...]:
        """(theta_1, ..., theta_n) in degrees."""
        return tuple(float(j.angle_deg) for j in self.joints)

    @property
    def absolute_angles_deg(self) -> np.ndarray:
        """phi_i = theta_1 + ... + theta_i reduced modulo 360, degrees, shape (n,).

        The joint angles are already reduced (:class:`Joint`), so no partial sum exceeds
        n turns and no digit of one angle is lost to a huge one before it; the sums are
        reduced once more so that every phi_i lies in (-360, 360).
        """
        phi = np.cumsum(self.angles_deg)
        return np.fmod(phi, 360.0) + 0.0

    @property
    def absolute_angles(self) -> np.ndarray:
        """phi_i = theta_1 + ... + theta_i, radians, shape (n,) (reduced modulo 360 degrees
        before the conversion)."""
        return np.radians(self.absolute_angles_deg)

    @property
    def joint_positions(self) -> np.ndarray:
        """Global positions of O_1 ... O_{n+1} (O_1 at the origin), m, shape (n + 1, 2)."""
        phi = self.absolute_angles
        lengths = np.array([link.length for link in self.links])
        steps = lengths[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
        return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])

    @property
    def total_length(self) -> float:
        """L_T = L_1 + ... + L_n, m."""
        return float(sum(link.length for link in self.links))

    @property
    def total_mass(self) -> float:
        """Mass of links and tip bodies, kg."""
        return float(sum(link.mass + link.tip_mass for link in self.links))

    @property
    def n_pins(self) -> int:
        """Number of joints with k_T = 0: each adds one 0 Hz rigid-body mode."""
        return sum(1 for j in self.joints if j.is_pin)

    def with_angles(self, angles_deg: Sequence[float]) -> Manipulator:
        """A new manipulator with theta_2 ... theta_n set to ``angles_deg`` (degrees)."""
        angles = list(angles_deg)
        if len(angles) != self.n_links - 1:
            raise ValueError(
                f"angles: expected {joint_angles_text(self.n_links)}, got {len(angles)}"
            )
        moved = (
            replace(j, angle_deg=float(a)) for j, a in zip(self.joints[1:], angles, strict=True)
        )
        joints = (self.joints[0], *moved)
        return replace(self, joints=joints)

    def with_joint_stiffness(self, index: int, stiffness: float | None) -> Manipulator:
        """A new manipulator with joint ``index`` (1-based; 1 is the shoulder) given k_T
        ``stiffness`` (N m/rad; ``None`` for rigid)."""
        if not 1 <= index <= self.n_links:
            raise ValueError(f"joint index must be in 1..{self.n_links}, got {index}")
        joints = list(self.joints)
        joints[index - 1] = replace(joints[index - 1], stiffness=stiffness)
        return replace(self, joints=tuple(joints))

    def thickened(self, factor: float) -> Manipulator:
        """Every link's in-plane thickness multiplied by ``factor`` (tip bodies unchanged)."""
        return replace(self, links=tuple(link.thickened(factor) for link in self.links))


# --------------------------------------------------------------------------------------------
# Stations
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stations:
    """The common sampling stations of mode shapes.

    Attributes
    ----------
    x : ndarray, shape (n, STATIONS_PER_LINK)
        Local abscissa of each station on its link, m.
    points : ndarray, shape (n * STATIONS_PER_LINK, 2)
        Undeformed global positions, m.
    link : ndarray of int, shape (n * STATIONS_PER_LINK,)
        1-based link number of each station.
    absolute_angles : ndarray, shape (n,)
        phi_i of each link, radians.
    """

    x: np.ndarray
    points: np.ndarray
    link: np.ndarray
    absolute_angles: np.ndarray

    def to_global(self, u_local: np.ndarray, v_local: np.ndarray) -> np.ndarray:
        """Global displacements from local axial and transverse ones, docs/FORMULATION.md (G.2).

        Parameters
        ----------
        u_local, v_local : ndarray, shape (..., n, STATIONS_PER_LINK)
            U and V of each link at its stations, in the link frame.

        Returns
        -------
        ndarray, shape (..., n * STATIONS_PER_LINK, 2)
        """
        c = np.cos(self.absolute_angles)[:, None]
        s = np.sin(self.absolute_angles)[:, None]
        gx = u_local * c - v_local * s
        gy = u_local * s + v_local * c
        out = np.stack([gx, gy], axis=-1)
        return out.reshape(*out.shape[:-3], -1, 2)


def stations(manipulator: Manipulator, per_link: int = STATIONS_PER_LINK) -> Stations:
    """Stations of ``manipulator``: ``per_link`` equally spaced points on each link, placed by
    the cumulative angles of docs/FORMULATION.md (G.1).

    Parameters
    ----------
    manipulator : Manipulator
    per_link : int
        Stations a link, both ends included (default :data:`STATIONS_PER_LINK`).

    Returns
    -------
    Stations
        ``x`` (n, per_link) local abscissae, m; ``points`` (n per_link, 2) global positions, m;
        ``link`` the 1-based link of each point; ``absolute_angles`` of the links, rad.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> from flexmodes import stations
    >>> st = stations(arm, per_link=5)
    >>> st.x
    array([[0.  , 0.25, 0.5 , 0.75, 1.  ]])
    >>> st.points.shape, st.link
    ((5, 2), array([1, 1, 1, 1, 1]))
    """
    lengths = np.array([link.length for link in manipulator.links])
    xi = np.linspace(0.0, 1.0, per_link)
    x = lengths[:, None] * xi[None, :]
    phi = manipulator.absolute_angles
    origins = manipulator.joint_positions[:-1]
    points = (
        origins[:, None, :] + x[:, :, None] * np.stack([np.cos(phi), np.sin(phi)], -1)[:, None, :]
    )
    link = np.repeat(np.arange(1, manipulator.n_links + 1), per_link)
    return Stations(x=x, points=points.reshape(-1, 2), link=link, absolute_angles=phi)
