"""The model summary: every input of an arm and the derived quantities an engineer checks.

For each link: length, section, material, area and second moment, then its mass, E I, E A,
k G A, slenderness L/h, Timoshenko cut-off frequency and the body at its end; for each joint:
its angle, its stiffness and that stiffness against E I / L of the links it joins (the scale
against which a joint is soft or as good as rigid); the totals. No solve.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from flexmodes.model import Box, Circle, Custom, Link, Manipulator, Rectangle, Tube
from validation.checks import Check
from validation.studies import ParseContext, SectionPlan, Study
from validation.studies.base import StudyReader, file_key
from validation.tables import Table

KEY = "model"
TITLE = "Model summary"


@dataclass(frozen=True)
class ModelSpec:
    """The arms to summarise.

    Attributes
    ----------
    cases : tuple of Manipulator
    """

    cases: tuple[Manipulator, ...]


@dataclass(frozen=True)
class ModelData:
    """What :func:`run` returns (the spec itself: nothing is solved).

    Attributes
    ----------
    spec : ModelSpec
    failures : tuple
        Always empty.
    """

    spec: ModelSpec
    failures: tuple = ()


def joint_scale(arm: Manipulator, joint: int) -> tuple[float, float]:
    """(smallest, largest) E I / L of the links joint ``joint`` (1-based) joins, N m/rad.

    The shoulder joins link 1 to the ground; joint i > 1 joins links i-1 and i. A joint
    spring k_T much larger than E I / L of its links is as good as rigid; much smaller, it
    is nearly a pin.
    """
    links = arm.links[max(0, joint - 2) : joint]
    values = [link.EI / link.length for link in links]
    return min(values), max(values)


def section_text(link: Link) -> str:
    """The section in words with its sizes in mm."""
    s = link.section

    def mm(x: float) -> str:
        return f"{1e3 * x:.4g}"

    if isinstance(s, Rectangle):
        return f"rectangle {mm(s.width)} x {mm(s.thickness)} mm"
    if isinstance(s, Box):
        return f"box {mm(s.width)} x {mm(s.thickness)} mm, wall {mm(s.wall)}"
    if isinstance(s, Circle):
        return f"circle d {mm(s.diameter)} mm"
    if isinstance(s, Tube):
        return f"tube d {mm(s.diameter)} mm, wall {mm(s.wall)}"
    assert isinstance(s, Custom)
    return "custom (A and I given)"


def _shear(link: Link) -> float:
    return link.k if link.has_shear_coefficient else math.nan


def _cutoff_hz(link: Link) -> float:
    if not link.has_shear_coefficient:
        return math.nan
    return link.cutoff_omega / (2.0 * math.pi)


def _stiffness_text(k: float | None) -> str:
    if k is None:
        return "rigid"
    if k == 0:
        return "pin (0)"
    return f"{k:.4g}"


def case_tables(arm: Manipulator, prefix: str) -> list[Table]:
    """The inputs, derived link quantities, joints and totals of one arm."""
    return [
        _inputs_table(arm, prefix),
        _derived_table(arm, prefix),
        _joints_table(arm, prefix),
        _totals_table(arm, prefix),
    ]


def _inputs_table(arm: Manipulator, prefix: str) -> Table:
    """Each link's length, section, material and tip body, as the case gives them."""
    links = arm.links
    return Table(
        key=f"{prefix}_links",
        title=f"{arm.name}: links (inputs)",
        columns=(
            "link",
            "L m",
            "section",
            "E Pa",
            "G Pa",
            "ν",
            "ρ kg/m^3",
            "A m^2",
            "I m^4",
            "tip body kg",
            "tip inertia kg m^2",
        ),
        rows=tuple(
            (
                i + 1,
                links[i].length,
                section_text(links[i]),
                links[i].E,
                links[i].G,
                links[i].material.nu,
                links[i].rho,
                links[i].area,
                links[i].second_moment,
                links[i].tip_mass,
                links[i].tip_inertia,
            )
            for i in range(arm.n_links)
        ),
        formats=("d", ".4g", "", ".4g", ".4g", ".3g", ".5g", ".4g", ".4g", ".4g", ".4g"),
        caption="Tip body: the rigid body fixed at the distal end of the link (a joint motor, "
        "or the payload of the last link).",
    )


def _derived_table(arm: Manipulator, prefix: str) -> Table:
    """Each link's mass, stiffnesses, shear coefficient, slenderness and cut-off."""
    links = arm.links
    return Table(
        key=f"{prefix}_derived",
        title=f"{arm.name}: links (derived)",
        columns=(
            "link",
            "mass kg",
            "E I N m^2",
            "E A N",
            "k",
            "k G A N",
            "E I / L N m/rad",
            "L/h",
            "Timoshenko cut-off Hz",
        ),
        rows=tuple(
            (
                i + 1,
                links[i].mass,
                links[i].EI,
                links[i].ES,
                _shear(links[i]),
                links[i].k * links[i].G * links[i].area
                if links[i].has_shear_coefficient
                else math.nan,
                links[i].EI / links[i].length,
                links[i].slenderness,
                _cutoff_hz(links[i]),
            )
            for i in range(arm.n_links)
        ),
        formats=("d", ".4g", ".4g", ".4g", ".4f", ".4g", ".4g", ".4g", ".4g"),
        caption="k: the shear coefficient (Cowper's for the shape unless given); h: the "
        "in-plane depth of the section; the Timoshenko cut-off sqrt(k G A / (ρ I)) / 2π is "
        "where the link's second spectrum begins (docs/FORMULATION.md (F.7)). L/h below about "
        "10 means shear and rotary inertia matter; below about 5, beam theory itself is in "
        "doubt.",
    )


def _joints_table(arm: Manipulator, prefix: str) -> Table:
    """Each joint's angle and stiffness beside the stiffness scale E I / L of its links."""
    joint_rows = []
    for j, joint in enumerate(arm.joints, start=1):
        lo, hi = joint_scale(arm, j)
        joined = "ground - link 1" if j == 1 else f"link {j - 1} - link {j}"
        ratio = math.nan if joint.stiffness is None else joint.stiffness / lo
        joint_rows.append(
            (j, joined, joint.angle_deg, _stiffness_text(joint.stiffness), lo, hi, ratio)
        )
    return Table(
        key=f"{prefix}_joints",
        title=f"{arm.name}: joints",
        columns=(
            "joint",
            "joins",
            "angle deg",
            "k_T N m/rad",
            "min E I / L N m/rad",
            "max E I / L N m/rad",
            "k_T / min E I / L",
        ),
        rows=tuple(joint_rows),
        formats=("d", "", "g", "", ".4g", ".4g", ".3g"),
        caption="Angle: theta_i from link i-1's axis (the ground's X0 for the shoulder); "
        "E I / L of the links the joint joins is the scale of its stiffness: a spring far "
        "above it is as good as rigid, far below it nearly a pin.",
    )


def _totals_table(arm: Manipulator, prefix: str) -> Table:
    """The arm's number of links, length and masses."""
    links = arm.links
    return Table(
        key=f"{prefix}_totals",
        title=f"{arm.name}: totals",
        columns=("links", "total length m", "links' mass kg", "bodies' mass kg", "total mass kg"),
        rows=(
            (
                arm.n_links,
                arm.total_length,
                sum(link.mass for link in links),
                sum(link.tip_mass for link in links),
                arm.total_mass,
            ),
        ),
        formats=("d", ".4g", ".4g", ".4g", ".4g"),
    )


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> ModelSpec:
    """The ``[model]`` table: ``cases = [...]`` (or one ``case``)."""
    if "case" in t:
        return ModelSpec((r.case(t, KEY),))
    v = t.get("cases")
    if not isinstance(v, list) or not v:
        raise r.fail(f"{KEY}.cases", repr(v), "a non-empty list of case file names")
    return ModelSpec(tuple(r.case_named(c, f"{KEY}.cases[{i}]") for i, c in enumerate(v)))


def section(data: ModelData, checks_: Sequence[Check]) -> SectionPlan:
    """One set of tables per arm."""
    tables = []
    notes = []
    for i, arm in enumerate(data.spec.cases):
        tables.extend(case_tables(arm, f"model_{i + 1}_{file_key(arm.name)[:40]}"))
        if arm.description:
            notes.append(f"{arm.name}: {arm.description}")
    names = ", ".join(a.name for a in data.spec.cases)
    return SectionPlan(
        text=f"Every input of {names} as the solvers read it (SI units), and the derived "
        "quantities to check it by.",
        tables=tuple(tables),
        notes=tuple(notes),
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="inputs",
    order=10,
    keys=("case", "cases"),
    parse=parse,
    run=lambda spec, run=None: ModelData(spec),
    planned=lambda spec: 0,
    checks=lambda data: [],
    section=section,
)
