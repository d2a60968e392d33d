"""Plausibility warnings (flexmodes.plausibility): values outside the physical range of
structural materials and arms are warned about, never refused, each naming its key, the
plausible range and the likely unit mistake; the ranges are those of docs/CASE_FORMAT.md."""

from __future__ import annotations

import copy
import re
import warnings
from pathlib import Path

import pytest

from flexmodes import plausibility as P
from flexmodes.cases import load_case, loads_case, parse_case, read_case
from flexmodes.errors import PlausibilityWarning
from flexmodes.model import Joint, Link, Manipulator, Material, Rectangle

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"

# the contract's example (docs/CASE_FORMAT.md): an aluminium two-link arm, plausible
BASE = {
    "name": "two-link arm",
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
}


def _warnings(doc: dict) -> tuple[PlausibilityWarning, ...]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parse_case(doc, source="arm.toml")
    found = tuple(w.message for w in caught)
    assert all(isinstance(w, PlausibilityWarning) for w in found)
    return found


def _set(doc: dict, path: str, value) -> dict:
    doc = copy.deepcopy(doc)
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    node = doc
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    node[parts[-1]] = value
    return doc


def test_the_example_of_the_contract_and_every_bundled_case_are_plausible() -> None:
    assert _warnings(BASE) == ()
    for path in sorted(CASES.glob("*.toml")):
        assert read_case(path).warnings == (), path.name


# (key, value, the key warned about, words of the found value, words of the hint):
# the unit mistakes of the issue and their neighbours
MISTAKES = [
    ("material.youngs_modulus", 210.0, "material.youngs_modulus", "210 Pa", "looks like GPa"),
    ("material.youngs_modulus", 7e4, "material.youngs_modulus", "70000 Pa", "looks like MPa"),
    ("material.youngs_modulus", 5e13, "material.youngs_modulus", "5e13 Pa", "exponent"),
    ("material.density", 2.7, "material.density", "2.7 kg/m^3", "looks like g/cm^3"),
    ("material.density", 2.7e-9, "material.density", "2.7e-9 kg/m^3", "looks like t/mm^3"),
    ("material.density", 1e5, "material.density", "1e5 kg/m^3", "exponent"),
    ("links[0].length", 500.0, "links[0].length", "500 m", "looks like mm (500 mm = 0.5 m)"),
    ("links[1].length", 1e-4, "links[1].length", "0.0001 m", "unit (m)"),
    ("section.width", 50.0, "section.width", "50 m", "looks like mm (50 mm = 0.05 m)"),
    ("links[1].section.thickness", 1e-6, "links[1].section.thickness", "1e-6 m", "unit (m)"),
    ("links[0].tip_mass", 500.0, "links[0].tip_mass", "500 kg", "looks like g (500 g = 0.5 kg)"),
    ("links[0].tip_inertia", 1000.0, "links[0].tip_inertia", "1000 kg m^2", "kg mm^2"),
]


@pytest.mark.parametrize(
    ("path", "value", "key", "found", "hint"), MISTAKES, ids=[f"{m[0]}={m[1]:g}" for m in MISTAKES]
)
def test_each_implausible_value_warns_once_naming_key_and_likely_mistake(
    path: str, value: float, key: str, found: str, hint: str
) -> None:
    # a link 0.1 mm long is also far too stubby (L/h = 0.025): that is a second key
    (w,) = [w for w in _warnings(_set(BASE, path, value)) if w.key == key]
    assert w.source == "arm.toml"
    assert w.found.startswith(found), w.found
    assert hint in w.hint, str(w)
    assert str(w).startswith(f"arm.toml: {key}: found {found}")
    assert "\n" not in str(w)


def test_every_length_in_mm_warns_on_every_length_and_size() -> None:
    """The issue's case: every length in mm (0.000509 Hz, silently, before)."""
    doc = copy.deepcopy(BASE)
    for link in doc["links"]:
        link["length"] *= 1000
        if "section" in link:
            link["section"] = {
                k: v * 1000 if k != "shape" else v for k, v in link["section"].items()
            }
    doc["section"] = {k: v * 1000 if k != "shape" else v for k, v in doc["section"].items()}
    keys = {w.key for w in _warnings(doc)}
    assert {"links[0].length", "links[1].length", "section.width"} <= keys
    assert all("mm" in w.hint for w in _warnings(doc))


def test_a_stubby_link_warns_that_beam_theory_is_in_doubt() -> None:
    """L/h = 0.8: a block, not a beam (treated as a beam silently, before)."""
    (w,) = _warnings(_set(BASE, "links[1].section.thickness", 0.625))
    assert w.key == "links[1]" and "L/h = 0.8" in w.found
    assert "beam theory is in doubt" in w.hint
    # the limit itself (L/h = 5, the bundled thick cantilever) is plausible
    assert _warnings(_set(BASE, "links[1].section.thickness", 0.1)) == ()


def test_a_shared_table_is_checked_once_under_its_own_key() -> None:
    found = _warnings(_set(BASE, "material.youngs_modulus", 70.0))
    assert [w.key for w in found] == ["material.youngs_modulus"]
    own = _set(
        BASE, "links[1].material", {"youngs_modulus": 70.0, "density": 2700.0, "poisson_ratio": 0.3}
    )
    assert [w.key for w in _warnings(own)] == ["links[1].material.youngs_modulus"]


def test_a_body_ratio_is_not_blamed_on_the_body_when_the_link_mass_is_suspect() -> None:
    """A density in g/cm^3 makes every body look 1000 times too heavy: only the density is
    named."""
    assert [w.key for w in _warnings(_set(BASE, "material.density", 2.7))] == ["material.density"]


def test_shear_modulus_and_its_poisson_ratio() -> None:
    doc = _set(BASE, "material", {"youngs_modulus": 70e9, "density": 2700.0, "shear_modulus": 26.0})
    (w,) = _warnings(doc)
    assert w.key == "material.shear_modulus" and "looks like GPa" in w.hint
    # E = 70 GPa with G = 100 GPa: nu = E / (2 G) - 1 = -0.65, possible; G = 20 GPa gives
    # nu = 0.75, which no isotropic material has
    assert _warnings(_set(doc, "material.shear_modulus", 100e9)) == ()
    (w,) = _warnings(_set(doc, "material.shear_modulus", 20e9))
    assert "Poisson's ratio 0.75" in w.found


def test_load_case_issues_the_warnings_and_read_case_returns_them(tmp_path: Path) -> None:
    text = (CASES / "three_link_industrial.toml").read_text()
    bad = tmp_path / "gpa.toml"
    bad.write_text(text.replace("youngs_modulus = 70.0e9", "youngs_modulus = 70.0"))
    with pytest.warns(PlausibilityWarning, match=r"material\.youngs_modulus: found 70 Pa") as rec:
        arm = load_case(bad)
    assert len(rec) == 1 and rec[0].filename == __file__  # points at the caller
    assert arm.links[0].E == 70.0  # solved as given, not refused
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = read_case(bad)
    assert loaded.manipulator == arm and len(loaded.warnings) == 1
    with pytest.warns(PlausibilityWarning):
        loads_case(bad.read_text(), source="gpa.toml")


def test_a_manipulator_built_in_python_is_checked_with_its_own_key_paths() -> None:
    steel_in_gpa = Material(youngs_modulus=210.0, density=7800.0, poisson_ratio=0.3)
    link = Link(length=1.0, material=steel_in_gpa, section=Rectangle(width=0.02, thickness=0.01))
    arm = Manipulator(name="x", links=(link, link), joints=(Joint(), Joint()))
    found = P.plausibility_warnings(arm)
    assert [w.key for w in found] == [
        "links[0].material.youngs_modulus",
        "links[1].material.youngs_modulus",
    ]
    assert found[0].source == "<model>"


def test_the_documented_ranges_are_the_ones_checked() -> None:
    """docs/CASE_FORMAT.md states each range; the constants are the same numbers."""
    doc = (ROOT / "docs" / "CASE_FORMAT.md").read_text()
    for rng in (P.YOUNGS_MODULUS, P.SHEAR_MODULUS, P.DENSITY, P.LENGTH, P.SECTION_SIZE):
        assert f"{P.number(rng.low)} to {P.number(rng.high)} {rng.unit}" in doc, rng
    assert f"L/h >= {P.number(P.MIN_SLENDERNESS)}" in doc
    assert f"{P.number(P.MAX_BODY_MASS_RATIO)} times the link's own mass" in doc
    assert f"{P.number(P.MAX_BODY_INERTIA_RATIO)} times the link's mass times L^2" in doc
