"""A model summary for people: what each link, joint and body of a manipulator amounts to.

``flexmodes check CASE.toml`` prints it (:func:`format_summary`), so that a unit mistake
shows as a number that is plainly wrong (a link of 500 m, a mass of 3e-5 kg) before any
solve. The numbers are the model's own properties (:mod:`flexmodes.model`); nothing here is
computed twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flexmodes.model import Box, Circle, Custom, Link, Manipulator, Rectangle, Section, Tube
from flexmodes.plausibility import number
from flexmodes.text import plural, printable


@dataclass(frozen=True)
class LinkSummary:
    """One link.

    Attributes
    ----------
    number : int
        1-based.
    length : float
        L, m.
    section : str
        Shape and dimensions, e.g. ``"box 80 x 120 mm, wall 5 mm"`` (width x in-plane
        thickness).
    area, second_moment : float
        A (m^2), I (m^4).
    EI : float
        Bending stiffness, N m^2.
    kGS : float or None
        Shear stiffness, N; ``None`` for a custom section without a shear coefficient.
    mass : float
        rho A L, kg.
    slenderness : float
        L / h.
    cutoff_hz : float or None
        Timoshenko cut-off frequency sqrt(k G S / (rho I)) / (2 pi), Hz; ``None`` without k.
    """

    number: int
    length: float
    section: str
    area: float
    second_moment: float
    EI: float
    kGS: float | None
    mass: float
    slenderness: float
    cutoff_hz: float | None


@dataclass(frozen=True)
class JointSummary:
    """One joint.

    Attributes
    ----------
    number : int
        1-based; 1 is the shoulder.
    angle_deg : float
        theta_i, degrees.
    stiffness : float or None
        k_T, N m/rad; ``None`` for a rigid joint.
    relative : tuple of (int, float)
        For each link the joint ties (link 1 for the shoulder, links i-1 and i otherwise),
        its number and k_T / (E I / L) of it; empty for a rigid joint.
    """

    number: int
    angle_deg: float
    stiffness: float | None
    relative: tuple[tuple[int, float], ...]


@dataclass(frozen=True)
class BodySummary:
    """The rigid body at the distal end of one link.

    Attributes
    ----------
    link : int
        1-based number of the link that carries it.
    mass : float
        M_i, kg.
    inertia : float
        J_i, kg m^2.
    mass_ratio : float
        M_i over the link's own mass.
    """

    link: int
    mass: float
    inertia: float
    mass_ratio: float


@dataclass(frozen=True)
class ModelSummary:
    """A manipulator's summary.

    Attributes
    ----------
    name : str
    links : tuple of LinkSummary
    joints : tuple of JointSummary
    bodies : tuple of BodySummary
        Only the links that carry a body (M or J > 0).
    total_length : float
        m.
    total_mass : float
        Links and bodies, kg.
    """

    name: str
    links: tuple[LinkSummary, ...]
    joints: tuple[JointSummary, ...]
    bodies: tuple[BodySummary, ...]
    total_length: float
    total_mass: float


def _mm(value: float) -> str:
    return number(value * 1e3)


def section_text(section: Section) -> str:
    """Shape and dimensions in mm: ``"rectangle 20 x 0.609 mm"`` (width x thickness),
    ``"box 80 x 120 mm, wall 5 mm"``, ``"circle 30 mm"``, ``"tube 30 mm, wall 2 mm"``,
    ``"custom"``."""
    if isinstance(section, Rectangle):
        return f"rectangle {_mm(section.width)} x {_mm(section.thickness)} mm"
    if isinstance(section, Box):
        return (
            f"box {_mm(section.width)} x {_mm(section.thickness)} mm, wall {_mm(section.wall)} mm"
        )
    if isinstance(section, Circle):
        return f"circle {_mm(section.diameter)} mm"
    if isinstance(section, Tube):
        return f"tube {_mm(section.diameter)} mm, wall {_mm(section.wall)} mm"
    assert isinstance(section, Custom)
    return "custom"


def _link(number_: int, link: Link) -> LinkSummary:
    has_k = link.has_shear_coefficient
    return LinkSummary(
        number=number_,
        length=link.length,
        section=section_text(link.section),
        area=link.area,
        second_moment=link.second_moment,
        EI=link.EI,
        kGS=link.kGS if has_k else None,
        mass=link.mass,
        slenderness=link.slenderness,
        cutoff_hz=link.cutoff_omega / (2.0 * math.pi) if has_k else None,
    )


def summarise(manipulator: Manipulator) -> ModelSummary:
    """The :class:`ModelSummary` of ``manipulator``."""
    links = manipulator.links
    joints = []
    for i, joint in enumerate(manipulator.joints):
        tied = (i,) if i == 0 else (i - 1, i)
        relative: tuple[tuple[int, float], ...] = ()
        if joint.stiffness is not None:
            relative = tuple(
                (j + 1, joint.stiffness / (links[j].EI / links[j].length)) for j in tied
            )
        joints.append(JointSummary(i + 1, joint.angle_deg, joint.stiffness, relative))
    bodies = tuple(
        BodySummary(i + 1, link.tip_mass, link.tip_inertia, link.tip_mass / link.mass)
        for i, link in enumerate(links)
        if link.tip_mass > 0 or link.tip_inertia > 0
    )
    return ModelSummary(
        name=manipulator.name,
        links=tuple(_link(i + 1, link) for i, link in enumerate(links)),
        joints=tuple(joints),
        bodies=bodies,
        total_length=manipulator.total_length,
        total_mass=manipulator.total_mass,
    )


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))
    out = [line.rstrip()]
    for r in rows:
        out.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return out


def _optional(value: float | None) -> str:
    return "-" if value is None else number(value)


def format_summary(summary: ModelSummary) -> str:
    """The summary as text: a title line, then tables of links, joints and bodies."""
    lines = [
        f"{printable(summary.name)}: {plural(len(summary.links), 'link')}, total length "
        f"{number(summary.total_length)} m, total mass {number(summary.total_mass)} kg",
        "",
    ]
    lines += _table(
        [
            "link",
            "length (m)",
            "section",
            "A (m^2)",
            "I (m^4)",
            "E I (N m^2)",
            "k G S (N)",
            "mass (kg)",
            "L/h",
            "Timoshenko cut-off (Hz)",
        ],
        [
            [
                str(s.number),
                number(s.length),
                s.section,
                number(s.area),
                number(s.second_moment),
                number(s.EI),
                _optional(s.kGS),
                number(s.mass),
                number(s.slenderness),
                _optional(s.cutoff_hz),
            ]
            for s in summary.links
        ],
    )
    lines.append("")
    joint_rows = []
    for j in summary.joints:
        if j.stiffness is None:
            stiffness, relative = "rigid", "-"
        else:
            stiffness = "0 (pin)" if j.stiffness == 0 else number(j.stiffness)
            relative = ", ".join(f"{number(r)} of link {k}" for k, r in j.relative)
        joint_rows.append([str(j.number), number(j.angle_deg), stiffness, relative])
    lines += _table(
        ["joint", "angle (deg)", "k_T (N m/rad)", "k_T / (E I / L)"],
        joint_rows,
    )
    lines.append("")
    if summary.bodies:
        lines += _table(
            ["body on link", "mass (kg)", "inertia (kg m^2)", "mass / link mass"],
            [
                [str(b.link), number(b.mass), number(b.inertia), number(b.mass_ratio)]
                for b in summary.bodies
            ],
        )
    else:
        lines.append("no bodies")
    return "\n".join(lines)
