"""Case files: every bundled case loads; every refusal of docs/CASE_FORMAT.md is made, with a
message naming the file, the key path, what was found and what is allowed."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest

from flexmodes.cases import load_case, loads_case, parse_case
from flexmodes.errors import CaseError
from flexmodes.model import Box, Rectangle, Tube

CASES = Path(__file__).resolve().parents[2] / "cases"

BASE = {
    "name": "two-link arm",
    "description": "test",
    "material": {"youngs_modulus": 70.0e9, "poisson_ratio": 0.33, "density": 2700.0},
    "section": {"shape": "rectangle", "width": 0.05, "thickness": 0.005},
    "links": [
        {"length": 0.5, "tip_mass": 0.5, "tip_inertia": 1.0e-3},
        {
            "length": 0.5,
            "section": {"shape": "rectangle", "width": 0.05, "thickness": 0.004},
            "tip_mass": 0.2,
            "tip_inertia": 5.0e-4,
        },
    ],
    "joints": [{"angle_deg": 0.0, "stiffness": "rigid"}, {"angle_deg": 45.0, "stiffness": 1e5}],
}


def _with(path: str, value, base=BASE):
    """A copy of ``base`` with the key ``path`` (dots and [i]) set to ``value``, or deleted when
    ``value`` is the DELETE marker."""
    doc = copy.deepcopy(base)
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    node = doc
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    last = parts[-1]
    key = int(last[1:-1]) if last.startswith("[") else last
    if value is DELETE:
        del node[key]
    else:
        node[key] = value
    return doc


DELETE = object()


def test_example_of_the_contract_loads() -> None:
    arm = parse_case(BASE, source="base.toml")
    assert arm.n_links == 2
    assert arm.links[1].section.thickness == 0.004
    assert arm.links[0].section.thickness == 0.005  # inherited default
    assert arm.joints[1].stiffness == 1e5 and arm.joints[0].is_rigid
    assert arm.angles_deg == (0.0, 45.0)


def test_joints_may_be_left_out() -> None:
    doc = _with("joints", DELETE)
    arm = parse_case(doc)
    assert all(j.is_rigid and j.angle_deg == 0.0 for j in arm.joints)


@pytest.mark.parametrize("path", sorted(CASES.glob("*.toml")), ids=lambda p: p.name)
def test_bundled_cases_load(path: Path) -> None:
    arm = load_case(path)
    assert arm.name and arm.description
    assert all(link.has_shear_coefficient for link in arm.links)


def test_bundled_cases_cover_what_the_issue_asks() -> None:
    arms = {p.stem: load_case(p) for p in CASES.glob("*.toml")}
    two = arms["two_link_paper"]
    assert two.n_links == 2 and 800 < two.links[0].length / two.links[1].section.thickness < 870
    three = arms["three_link_industrial"]
    assert three.n_links == 3 and all(isinstance(li.section, Box) for li in three.links)
    assert all(0.8 <= li.length <= 1.5 for li in three.links)
    singles = [a for a in arms.values() if a.n_links == 1]
    assert len(singles) >= 2
    assert any(isinstance(a.links[0].section, Tube) and a.links[0].tip_mass > 0 for a in singles)
    assert any(isinstance(a.links[0].section, Rectangle) for a in singles)


# (key path, value, found text, allowed text) for every refusal in CASE_FORMAT.md
REFUSALS = [
    # missing required keys
    ("name", DELETE, "missing", "required"),
    ("links", DELETE, "missing", "required"),
    ("links[0].length", DELETE, "missing", "required"),
    ("material.density", DELETE, "missing", "required"),
    ("material.youngs_modulus", DELETE, "missing", "required"),
    ("section.shape", DELETE, "missing", "required"),
    ("links[1].section.thickness", DELETE, "missing", "required"),
    # unknown keys (typos)
    ("lnks", [], "unknown key", "one of name"),
    ("material.youngs_modulos", 1.0, "unknown key", "youngs_modulus"),
    ("section.thicknes", 0.1, "unknown key", "thickness"),
    ("links[0].tipmass", 0.1, "unknown key", "tip_mass"),
    ("joints[1].angle", 0.1, "unknown key", "angle_deg"),
    # wrong types
    ("name", 3, "3", "a string"),
    ("links[0].length", "0.5", "'0.5' (a string)", "a number > 0"),
    ("links[0].length", True, "true (a boolean)", "a number > 0"),
    ("material", 1.0, "1.0", "a table"),
    ("links", {"length": 1.0}, "a table", "an array"),
    ("joints[0].stiffness", "stiff", "'stiff' (a string)", '"rigid" or a number >= 0'),
    ("joints[0].stiffness", True, "true (a boolean)", '"rigid" or a number >= 0'),
    ("section.shape", "square", "'square' (a string)", '"rectangle", "box"'),
    # non-physical values
    ("links[0].length", 0.0, "0.0", "a number > 0"),
    ("links[0].length", -1.0, "-1.0", "a number > 0"),
    ("material.youngs_modulus", -70e9, "-70000000000.0", "a number > 0"),
    ("material.density", 0, "0", "a number > 0"),
    ("links[1].section.thickness", -0.004, "-0.004", "a number > 0"),
    ("section.width", 0.0, "0.0", "a number > 0"),
    ("material.poisson_ratio", 0.5, "0.5", "(-1, 0.5)"),
    ("material.poisson_ratio", -1.0, "-1.0", "(-1, 0.5)"),
    ("links[0].tip_mass", -0.1, "-0.1", "a number >= 0"),
    ("links[0].tip_inertia", -1e-3, "-0.001", "a number >= 0"),
    ("joints[1].stiffness", -5.0, "-5.0", "a number >= 0"),
    ("links[0].length", math.nan, "nan", "a finite number"),
    ("links[0].tip_mass", math.inf, "inf", "a finite number"),
    ("joints[1].angle_deg", math.inf, "inf", "a finite number"),
    ("links[0].shear_coefficient", 1.5, "1.5", "(0, 1]"),
    ("links[0].shear_coefficient", 0.0, "0.0", "(0, 1]"),
    ("joints", [{"angle_deg": 0.0}], "1 [[joints]] for 2 [[links]]", "exactly one [[joints]]"),
    ("joints", [{}, {}, {}], "3 [[joints]] for 2 [[links]]", "exactly one [[joints]]"),
]


@pytest.mark.parametrize(
    ("path", "value", "found", "allowed"), REFUSALS, ids=[f"{r[0]}={r[1]!r}"[:40] for r in REFUSALS]
)
def test_refusal_names_file_key_found_and_allowed(path, value, found, allowed) -> None:
    doc = _with(path, value)
    with pytest.raises(CaseError) as info:
        parse_case(doc, source="arm.toml")
    msg = str(info.value)
    assert msg.startswith("arm.toml: ")
    key = info.value.key
    # the key path named is the one broken
    assert key == path
    assert found in msg, msg
    assert allowed in msg, msg


def test_both_poisson_ratio_and_shear_modulus() -> None:
    doc = _with("material.shear_modulus", 26e9)
    with pytest.raises(CaseError, match=r"material\.poisson_ratio: found both .* not both"):
        parse_case(doc, source="arm.toml")


def test_neither_poisson_ratio_nor_shear_modulus() -> None:
    doc = _with("material.poisson_ratio", DELETE)
    with pytest.raises(CaseError, match="neither"):
        parse_case(doc, source="arm.toml")


@pytest.mark.parametrize(
    ("section", "key"),
    [
        ({"shape": "box", "width": 0.08, "thickness": 0.12, "wall": 0.04}, "wall"),
        ({"shape": "tube", "diameter": 0.03, "wall": 0.015}, "wall"),
        ({"shape": "custom", "area": -1.0, "second_moment": 1e-9}, "area"),
        ({"shape": "custom", "area": 1e-4, "second_moment": 0.0}, "second_moment"),
        ({"shape": "circle", "diameter": 0.0}, "diameter"),
        ({"shape": "circle", "diameter": 0.01, "wall": 0.001}, "wall"),
    ],
)
def test_section_refusals(section: dict, key: str) -> None:
    doc = _with("links[1].section", section)
    with pytest.raises(CaseError) as info:
        parse_case(doc, source="arm.toml")
    assert info.value.key == f"links[1].section.{key}"


def test_link_without_material_or_section() -> None:
    doc = _with("material", DELETE)
    with pytest.raises(CaseError, match=r"links\[0\]\.material"):
        parse_case(doc)
    doc = _with("section", DELETE)
    with pytest.raises(CaseError, match=r"links\[0\]\.section"):
        parse_case(doc)


def test_invalid_toml_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(CaseError, match=r"bad\.toml: found invalid TOML"):
        loads_case("name = 'x\nlinks = [", source="bad.toml")
    with pytest.raises(CaseError, match="no such file"):
        load_case(tmp_path / "absent.toml")


def test_nan_written_in_toml_is_refused() -> None:
    text = """
name = "x"
[material]
youngs_modulus = nan
poisson_ratio = 0.3
density = 7800.0
[section]
shape = "circle"
diameter = 0.01
[[links]]
length = 1.0
"""
    with pytest.raises(CaseError, match=r"x.toml: material\.youngs_modulus: found nan"):
        loads_case(text, source="x.toml")


# messages worded for people: no "a number > -inf", no "an array of 1", a NaN told what
# finite range is allowed
WORDING = [
    ("joints[1].angle_deg", "45", "found '45' (a string); allowed: a number"),
    ("joints[1].angle_deg", math.nan, "found nan; allowed: a finite number"),
    ("links[0].length", math.nan, "found nan; allowed: a finite number > 0"),
    ("links[0].tip_mass", math.inf, "found inf; allowed: a finite number >= 0"),
    ("material.poisson_ratio", math.nan, "found nan; allowed: a finite number in (-1, 0.5)"),
    ("links", [], "found an empty array; allowed: an array of at least one [[links]] table"),
    ("material", [1.0], "found an array of 1 value; allowed: a table"),
    ("section", [1.0, 2.0], "found an array of 2 values; allowed: a table"),
    ("links[0].length", 10**400, "found an integer too large for a float; allowed: a number > 0"),
]


@pytest.mark.parametrize(
    ("path", "value", "text"), WORDING, ids=[f"{w[0]}={w[1]!r}"[:40] for w in WORDING]
)
def test_refusals_read_for_people(path: str, value, text: str) -> None:
    with pytest.raises(CaseError) as info:
        parse_case(_with(path, value), source="arm.toml")
    assert str(info.value) == f"arm.toml: {path}: {text}"
    assert "inf)" not in str(info.value) and "> -inf" not in str(info.value)
