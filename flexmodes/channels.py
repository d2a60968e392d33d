"""Inputs and outputs of frequency responses and state-space models.

Every solver turns the same channels into its own vectors, so that the exact receptances,
the modal superpositions of fem and exudyn and the state-space models all answer the same
question. Numbering follows docs/CASE_FORMAT.md: joint 1 is the shoulder, joint j ties link
j-1 to link j; point P is the joint O_P (P = 2 .. n + 1; O_{n+1} is the free end, ``tip``);
link i runs from O_i to O_{i+1}. Directions x and y are global.

Inputs (the cause, per unit):

- :class:`JointTorque` ``torque:J``: a motor torque (N m) acting across elastic joint J,
  +1 on link J and -1 on link J-1 (or the ground); it does work on the joint's relative
  rotation. A rigid joint has none: a torque across it does no work.
- :class:`PointForce` ``force:P:x`` (or ``:y``): a force (N) on the joint point O_P.
- :class:`BaseRotation` ``base``: the angular acceleration (rad/s^2) of the ground about
  O_1; outputs then are measured in the frame that turns with the ground (relative motion).

Outputs (the response):

- :class:`JointAngle` ``angle:J``: the relative rotation (rad) of elastic joint J (after
  minus before), collocated with ``torque:J``.
- :class:`PointMotion` ``disp:P:x`` / ``acc:P:y``: displacement (m) or acceleration (m/s^2)
  of O_P.
- :class:`Strain` ``strain:I[:X[:Y]]``: the axial strain of link I at abscissa X (m,
  default 0: the root) and fibre Y (m from the neutral axis along the local transverse axis,
  default half the section depth), eps = N / (E S) - Y M / (E I) (0 axial part for the
  inextensible theory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from flexmodes.errors import CaseError
from flexmodes.model import Manipulator

Direction = Literal["x", "y"]


@dataclass(frozen=True)
class JointTorque:
    """A unit torque across joint ``joint`` (1-based; 1 the shoulder), N m."""

    joint: int

    @property
    def label(self) -> str:
        """The spec string, e.g. ``torque:2``."""
        return f"torque:{self.joint}"

    @property
    def unit(self) -> str:
        return "N m"


@dataclass(frozen=True)
class PointForce:
    """A unit force on the joint point O_``point`` (2 .. n + 1) along global ``direction``, N."""

    point: int
    direction: Direction

    @property
    def label(self) -> str:
        return f"force:{self.point}:{self.direction}"

    @property
    def unit(self) -> str:
        return "N"


@dataclass(frozen=True)
class BaseRotation:
    """A unit angular acceleration of the ground about O_1, rad/s^2 (outputs relative)."""

    @property
    def label(self) -> str:
        return "base"

    @property
    def unit(self) -> str:
        return "rad/s^2"


@dataclass(frozen=True)
class JointAngle:
    """The relative rotation of joint ``joint`` (1-based), rad."""

    joint: int

    @property
    def label(self) -> str:
        return f"angle:{self.joint}"

    @property
    def unit(self) -> str:
        return "rad"


@dataclass(frozen=True)
class PointMotion:
    """Displacement (m) or acceleration (m/s^2) of O_``point`` along global ``direction``."""

    point: int
    direction: Direction
    kind: Literal["displacement", "acceleration"] = "displacement"

    @property
    def label(self) -> str:
        return f"{'disp' if self.kind == 'displacement' else 'acc'}:{self.point}:{self.direction}"

    @property
    def unit(self) -> str:
        return "m" if self.kind == "displacement" else "m/s^2"


@dataclass(frozen=True)
class Strain:
    """Axial strain of link ``link`` (1-based) at abscissa ``x`` (m) and fibre ``fibre`` (m from
    the neutral axis, along the local transverse axis; None for half the section depth)."""

    link: int
    x: float = 0.0
    fibre: float | None = None

    @property
    def label(self) -> str:
        text = f"strain:{self.link}:{self.x:g}"
        return text if self.fibre is None else f"{text}:{self.fibre:g}"

    @property
    def unit(self) -> str:
        return "1"

    def fibre_of(self, manipulator: Manipulator) -> float:
        """The fibre distance, m: as given, or half the depth of the link's section."""
        if self.fibre is not None:
            return float(self.fibre)
        return 0.5 * float(manipulator.links[self.link - 1].section.depth)


Input = JointTorque | PointForce | BaseRotation
Output = JointAngle | PointMotion | Strain

INPUT_SPECS = "torque:J, force:P:x|y or base"
OUTPUT_SPECS = "angle:J, disp:P:x|y, acc:P:x|y or strain:I[:X[:Y]]"


def _fail(option: str, spec: str, allowed: str) -> CaseError:
    return CaseError("<command line>", option, repr(spec), allowed)


def _integer(text: str, option: str, spec: str, allowed: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise _fail(option, spec, allowed) from None


def parse_input(spec: str, manipulator: Manipulator, *, option: str = "--inputs") -> Input:
    """An input from its spec string (``torque:2``, ``force:tip:y``, ``base``), checked
    against ``manipulator``.

    Raises
    ------
    CaseError
        Naming ``option``, the spec and what is allowed.
    """
    parts = spec.strip().split(":")
    n = manipulator.n_links
    if parts == ["base"]:
        return BaseRotation()
    if parts[0] == "torque" and len(parts) == 2:
        allowed = f"torque:J with J an elastic joint in 1..{n}"
        j = _integer(parts[1], option, spec, allowed)
        _check_elastic(j, manipulator, option, spec, allowed)
        return JointTorque(j)
    if parts[0] == "force" and len(parts) == 3:
        allowed = f"force:P:x or force:P:y with P in 2..{n + 1} or tip"
        p = _point(parts[1], n, option, spec, allowed)
        return PointForce(p, _direction(parts[2], option, spec, allowed))
    raise _fail(option, spec, INPUT_SPECS)


def parse_output(spec: str, manipulator: Manipulator, *, option: str = "--outputs") -> Output:
    """An output from its spec string (``angle:2``, ``disp:tip:y``, ``acc:3:x``,
    ``strain:1``, ``strain:1:0.1:0.003``), checked against ``manipulator``."""
    parts = spec.strip().split(":")
    n = manipulator.n_links
    if parts[0] == "angle" and len(parts) == 2:
        allowed = f"angle:J with J an elastic joint in 1..{n}"
        j = _integer(parts[1], option, spec, allowed)
        _check_elastic(j, manipulator, option, spec, allowed)
        return JointAngle(j)
    if parts[0] in ("disp", "acc") and len(parts) == 3:
        allowed = f"{parts[0]}:P:x or {parts[0]}:P:y with P in 2..{n + 1} or tip"
        p = _point(parts[1], n, option, spec, allowed)
        kind: Literal["displacement", "acceleration"] = (
            "displacement" if parts[0] == "disp" else "acceleration"
        )
        return PointMotion(p, _direction(parts[2], option, spec, allowed), kind)
    if parts[0] == "strain" and 2 <= len(parts) <= 4:
        allowed = f"strain:I[:X[:Y]] with I in 1..{n}, X in [0, L_I] m, Y a fibre distance in m"
        i = _integer(parts[1], option, spec, allowed)
        if not 1 <= i <= n:
            raise _fail(option, spec, allowed)
        try:
            x = float(parts[2]) if len(parts) > 2 else 0.0
            y = float(parts[3]) if len(parts) > 3 else None
        except ValueError:
            raise _fail(option, spec, allowed) from None
        length = manipulator.links[i - 1].length
        if not (math.isfinite(x) and 0.0 <= x <= length) or (
            y is not None and not math.isfinite(y)
        ):
            raise _fail(option, spec, allowed)
        return Strain(i, x, y)
    raise _fail(option, spec, OUTPUT_SPECS)


def _point(text: str, n: int, option: str, spec: str, allowed: str) -> int:
    p = n + 1 if text == "tip" else _integer(text, option, spec, allowed)
    if not 2 <= p <= n + 1:
        raise _fail(option, spec, allowed)
    return p


def _direction(text: str, option: str, spec: str, allowed: str) -> Direction:
    if text not in ("x", "y"):
        raise _fail(option, spec, allowed)
    return text  # type: ignore[return-value]


def _check_elastic(j: int, manipulator: Manipulator, option: str, spec: str, allowed: str):
    if not 1 <= j <= manipulator.n_links:
        raise _fail(option, spec, allowed)
    if manipulator.joints[j - 1].is_rigid:
        raise CaseError(
            "<command line>",
            option,
            f"{spec!r} at joint {j}, which is rigid (joints[{j - 1}].stiffness)",
            allowed + " (a rigid joint has no relative rotation: give it a stiffness)",
        )


def check_channels(manipulator: Manipulator, inputs, outputs) -> None:
    """Check channel objects against ``manipulator``; ValueError naming the first bad one."""
    n = manipulator.n_links
    for ch in (*inputs, *outputs):
        if isinstance(ch, JointTorque | JointAngle):
            if not 1 <= ch.joint <= n:
                raise ValueError(f"{ch.label}: joint must be in 1..{n}")
            if manipulator.joints[ch.joint - 1].is_rigid:
                raise ValueError(
                    f"{ch.label}: joint {ch.joint} is rigid; a torque or angle needs an elastic "
                    "joint (a stiffness >= 0)"
                )
        elif isinstance(ch, PointForce | PointMotion):
            if not 2 <= ch.point <= n + 1 or ch.direction not in ("x", "y"):
                raise ValueError(f"{ch.label}: point must be in 2..{n + 1}, direction x or y")
        elif isinstance(ch, Strain):
            if not 1 <= ch.link <= n or not 0.0 <= ch.x <= manipulator.links[ch.link - 1].length:
                raise ValueError(f"{ch.label}: link must be in 1..{n}, x in [0, L]")
        elif not isinstance(ch, BaseRotation):
            raise ValueError(f"not an input or output channel: {ch!r}")
    if any(not isinstance(c, JointTorque | PointForce | BaseRotation) for c in inputs):
        raise ValueError("inputs must be JointTorque, PointForce or BaseRotation")
    if any(not isinstance(c, JointAngle | PointMotion | Strain) for c in outputs):
        raise ValueError("outputs must be JointAngle, PointMotion or Strain")
