"""Case files (TOML) in, :class:`~flexmodes.model.Manipulator` out.

The format is the contract of ``docs/CASE_FORMAT.md``. Every refusal raises
:class:`~flexmodes.errors.CaseError` naming the file, the key path (0-based array indices,
for example ``links[1].section.thickness``), what was found and what is allowed, before any
computation starts. A valid case whose values lie outside the physical range of structural
materials and arms is not refused: each such value is a
:class:`~flexmodes.errors.PlausibilityWarning` (:mod:`flexmodes.plausibility`), issued by
:func:`load_case` or returned by :func:`read_case`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexmodes.errors import CaseError, PlausibilityWarning
from flexmodes.model import (
    SECTION_SHAPES,
    Box,
    Circle,
    Custom,
    Joint,
    Link,
    Manipulator,
    Material,
    Rectangle,
    Section,
    Tube,
)
from flexmodes.plausibility import KeyPaths, plausibility_warnings
from flexmodes.text import plural
from flexmodes.tomlfile import parse_toml, read_toml

_TOP_KEYS = ("name", "description", "material", "section", "links", "joints")
_MATERIAL_KEYS = ("youngs_modulus", "poisson_ratio", "shear_modulus", "density")
_LINK_KEYS = ("length", "tip_mass", "tip_inertia", "material", "section", "shear_coefficient")
_JOINT_KEYS = ("angle_deg", "stiffness")
_SECTION_KEYS = {
    "rectangle": ("width", "thickness"),
    "box": ("width", "thickness", "wall"),
    "circle": ("diameter",),
    "tube": ("diameter", "wall"),
    "custom": ("area", "second_moment"),
}
_SECTION_TYPES = {"rectangle": Rectangle, "box": Box, "circle": Circle, "tube": Tube}


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, str):
        return f"{value!r} (a string)"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return f"an array of {plural(len(value), 'value')}" if value else "an empty array"
    return repr(value)


def _range_text(low: float, low_open: bool, high: float, *, finite: bool = False) -> str:
    """The allowed values, for people: "a number > 0", "a number in (-1, 0.5)", "a number"
    (no bound is written as "> -inf"); "a finite number ..." for a NaN or infinity found."""
    noun = "a finite number" if finite else "a number"
    has_low, has_high = low != -math.inf, high != math.inf
    if has_low and has_high:
        return f"{noun} in {'(' if low_open else '['}{low:g}, {high:g})"
    if has_low:
        return f"{noun} {'>' if low_open else '>='} {low:g}"
    if has_high:
        return f"{noun} < {high:g}"
    return noun


class _Reader:
    """Reads one parsed TOML document, remembering the file for every message."""

    def __init__(self, source: str) -> None:
        self.source = source
        # where each link's material and section came from, for the plausibility warnings
        self.key_paths: list[KeyPaths] = []

    def fail(self, key: str, found: str, allowed: str) -> CaseError:
        return CaseError(self.source, key, found, allowed)

    def table(self, value: Any, key: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(key, _describe(value), "a table")
        return value

    def known_keys(self, table: Mapping[str, Any], key: str, allowed: tuple[str, ...]) -> None:
        for name in table:
            if name not in allowed:
                path = f"{key}.{name}" if key else name
                raise self.fail(
                    path, "an unknown key", "one of " + ", ".join(allowed) + " (check spelling)"
                )

    def required(self, table: Mapping[str, Any], name: str, key: str) -> Any:
        if name not in table:
            path = f"{key}.{name}" if key else name
            raise self.fail(path, "nothing (the key is missing)", "a value: it is required")
        return table[name]

    def number(
        self, value: Any, key: str, *, low: float, low_open: bool = True, high: float = math.inf
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, _describe(value), _range_text(low, low_open, high))
        try:
            v = float(value)
        except OverflowError:
            # an integer of hundreds of digits: past any float
            raise self.fail(
                key, "an integer too large for a float", _range_text(low, low_open, high)
            ) from None
        if not math.isfinite(v):
            raise self.fail(key, repr(value), _range_text(low, low_open, high, finite=True))
        too_low = v <= low if low_open else v < low
        if too_low or v >= high:
            raise self.fail(key, repr(value), _range_text(low, low_open, high))
        return v

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, _describe(value), "a string")
        return value

    # ----------------------------------------------------------------------------------------
    def material(self, value: Any, key: str) -> Material:
        t = self.table(value, key)
        self.known_keys(t, key, _MATERIAL_KEYS)
        e = self.number(self.required(t, "youngs_modulus", key), f"{key}.youngs_modulus", low=0)
        rho = self.number(self.required(t, "density", key), f"{key}.density", low=0)
        has_nu, has_g = "poisson_ratio" in t, "shear_modulus" in t
        if has_nu and has_g:
            raise self.fail(
                f"{key}.poisson_ratio",
                f"both poisson_ratio = {t['poisson_ratio']!r} and shear_modulus = "
                f"{t['shear_modulus']!r}",
                "one of poisson_ratio or shear_modulus, not both",
            )
        if not (has_nu or has_g):
            raise self.fail(
                f"{key}.poisson_ratio",
                "neither poisson_ratio nor shear_modulus",
                "one of poisson_ratio (in (-1, 0.5)) or shear_modulus (Pa, > 0)",
            )
        if has_nu:
            nu = self.number(t["poisson_ratio"], f"{key}.poisson_ratio", low=-1.0, high=0.5)
            return Material(youngs_modulus=e, density=rho, poisson_ratio=nu)
        g = self.number(t["shear_modulus"], f"{key}.shear_modulus", low=0)
        return Material(youngs_modulus=e, density=rho, shear_modulus=g)

    def section(self, value: Any, key: str) -> Section:
        t = self.table(value, key)
        shape = self.required(t, "shape", key)
        if not isinstance(shape, str) or shape not in SECTION_SHAPES:
            raise self.fail(
                f"{key}.shape",
                _describe(shape),
                "one of " + ", ".join(f'"{s}"' for s in SECTION_SHAPES),
            )
        names = _SECTION_KEYS[shape]
        self.known_keys(t, key, ("shape", *names, "shear_coefficient"))
        vals = {n: self.number(self.required(t, n, key), f"{key}.{n}", low=0) for n in names}
        k = None
        if "shear_coefficient" in t:
            k = self.shear_coefficient(t["shear_coefficient"], f"{key}.shear_coefficient")
        if shape in ("box", "tube"):
            outer = min(vals["width"], vals["thickness"]) if shape == "box" else vals["diameter"]
            if vals["wall"] >= 0.5 * outer:
                raise self.fail(
                    f"{key}.wall",
                    repr(t["wall"]),
                    f"a number > 0 and < half the outer size ({0.5 * outer:g} m)",
                )
        if shape == "custom":
            return Custom(
                area=vals["area"], second_moment=vals["second_moment"], shear_coefficient=k
            )
        return _SECTION_TYPES[shape](**vals, shear_coefficient=k)

    def shear_coefficient(self, value: Any, key: str) -> float:
        # the interval is (0, 1]: closed at 1, which the open-ended helper cannot say
        if not isinstance(value, bool) and isinstance(value, int | float) and value == 1.0:
            return 1.0
        try:
            return self.number(value, key, low=0.0, high=1.0)
        except CaseError:
            raise self.fail(key, _describe(value), "a number in (0, 1]") from None

    def joint(self, value: Any, key: str) -> Joint:
        t = self.table(value, key)
        self.known_keys(t, key, _JOINT_KEYS)
        angle = 0.0
        if "angle_deg" in t:
            angle = self.number(t["angle_deg"], f"{key}.angle_deg", low=-math.inf)
        stiffness: float | None = None
        if "stiffness" in t:
            s = t["stiffness"]
            if isinstance(s, str):
                if s != "rigid":
                    raise self.fail(
                        f"{key}.stiffness", _describe(s), '"rigid" or a number >= 0 (N m/rad)'
                    )
            else:
                if isinstance(s, bool) or not isinstance(s, int | float):
                    raise self.fail(
                        f"{key}.stiffness", _describe(s), '"rigid" or a number >= 0 (N m/rad)'
                    )
                stiffness = self.number(s, f"{key}.stiffness", low=0.0, low_open=False)
        return Joint(angle_deg=angle, stiffness=stiffness)

    def manipulator(self, doc: Mapping[str, Any]) -> Manipulator:
        self.known_keys(doc, "", _TOP_KEYS)
        name = self.string(self.required(doc, "name", ""), "name")
        description = ""
        if "description" in doc:
            description = self.string(doc["description"], "description")
        default_material = self.material(doc["material"], "material") if "material" in doc else None
        default_section = self.section(doc["section"], "section") if "section" in doc else None
        links_raw = self.required(doc, "links", "")
        if not isinstance(links_raw, list) or not links_raw:
            raise self.fail(
                "links", _describe(links_raw), "an array of at least one [[links]] table"
            )
        links = []
        for i, raw in enumerate(links_raw):
            key = f"links[{i}]"
            t = self.table(raw, key)
            self.known_keys(t, key, _LINK_KEYS)
            length = self.number(self.required(t, "length", key), f"{key}.length", low=0)
            material_key = f"{key}.material" if "material" in t else "material"
            section_key = f"{key}.section" if "section" in t else "section"
            if "material" in t:
                material = self.material(t["material"], f"{key}.material")
            elif default_material is not None:
                material = default_material
            else:
                raise self.fail(
                    f"{key}.material",
                    "no material for this link",
                    "a top-level [material] table or a material in the link",
                )
            if "section" in t:
                section = self.section(t["section"], f"{key}.section")
            elif default_section is not None:
                section = default_section
            else:
                raise self.fail(
                    f"{key}.section",
                    "no section for this link",
                    "a top-level [section] table or a section in the link",
                )
            tip_mass = self.number(
                t.get("tip_mass", 0.0), f"{key}.tip_mass", low=0.0, low_open=False
            )
            tip_inertia = self.number(
                t.get("tip_inertia", 0.0), f"{key}.tip_inertia", low=0.0, low_open=False
            )
            k = None
            if "shear_coefficient" in t:
                k = self.shear_coefficient(t["shear_coefficient"], f"{key}.shear_coefficient")
            self.key_paths.append(KeyPaths(material_key, section_key))
            links.append(
                Link(
                    length=length,
                    material=material,
                    section=section,
                    tip_mass=tip_mass,
                    tip_inertia=tip_inertia,
                    shear_coefficient=k,
                )
            )
        if "joints" in doc:
            joints_raw = doc["joints"]
            if not isinstance(joints_raw, list):
                raise self.fail("joints", _describe(joints_raw), "an array of [[joints]] tables")
            if len(joints_raw) != len(links):
                raise self.fail(
                    "joints",
                    f"{len(joints_raw)} [[joints]] for {len(links)} [[links]]",
                    f"exactly one [[joints]] per link ({len(links)}), or no [[joints]] at all",
                )
            joints = tuple(self.joint(raw, f"joints[{i}]") for i, raw in enumerate(joints_raw))
        else:
            joints = tuple(Joint() for _ in links)
        return Manipulator(name=name, links=tuple(links), joints=joints, description=description)


@dataclass(frozen=True)
class LoadedCase:
    """A case file read and checked, with what looks implausible in it.

    Attributes
    ----------
    manipulator : Manipulator
    warnings : tuple of PlausibilityWarning
        One per implausible value (:mod:`flexmodes.plausibility`); the case is valid and
        solved as given.
    source : str
        The file name used in messages.
    """

    manipulator: Manipulator
    warnings: tuple[PlausibilityWarning, ...]
    source: str


def _checked(doc: Mapping[str, Any], source: str) -> LoadedCase:
    reader = _Reader(source)
    manipulator = reader.manipulator(doc)
    found = plausibility_warnings(manipulator, source=source, key_paths=reader.key_paths)
    return LoadedCase(manipulator=manipulator, warnings=found, source=source)


def _issue(case: LoadedCase) -> Manipulator:
    # stacklevel 3: the warning points at the caller of load_case / loads_case / parse_case
    for w in case.warnings:
        warnings.warn(w, stacklevel=3)
    return case.manipulator


def read_case(path: str | Path) -> LoadedCase:
    """Read and check a case file; return the manipulator and its plausibility warnings
    (without issuing them).

    Parameters
    ----------
    path : str or Path
        A TOML case file.

    Returns
    -------
    LoadedCase

    Raises
    ------
    CaseError
        If the file cannot be read, is not valid TOML, or breaks the format.

    Examples
    --------
    >>> from flexmodes import read_case
    >>> from validation.bundled import case_path
    >>> loaded = read_case(case_path("cantilever_slender"))
    >>> loaded.manipulator.name, loaded.warnings
    ('slender steel cantilever', ())
    """
    source = str(Path(path))
    return _checked(read_toml(path, kind="case file"), source)


def parse_case(doc: Mapping[str, Any], *, source: str = "<case>") -> Manipulator:
    """Build a manipulator from an already parsed case document.

    Each implausible value (:mod:`flexmodes.plausibility`) is issued as a
    :class:`~flexmodes.errors.PlausibilityWarning` with :func:`warnings.warn`.

    Parameters
    ----------
    doc : Mapping
        The TOML document as a mapping.
    source : str
        Name used in error messages.

    Raises
    ------
    CaseError
        For any refusal of ``docs/CASE_FORMAT.md``.

    Examples
    --------
    >>> import tomllib
    >>> from flexmodes import parse_case
    >>> doc = tomllib.loads('''
    ... name = "pinned strip"
    ... [[links]]
    ... length = 0.5
    ... material = { youngs_modulus = 70e9, poisson_ratio = 0.33, density = 2700.0 }
    ... section = { shape = "circle", diameter = 0.01 }
    ... [[joints]]
    ... stiffness = 0.0
    ... ''')
    >>> parse_case(doc, source="my dict").joints[0].stiffness  # 0: a pin
    0.0
    """
    return _issue(_checked(doc, source))


def loads_case(text: str, *, source: str = "<string>") -> Manipulator:
    """Parse a case from TOML text (the format of ``docs/CASE_FORMAT.md``).

    Parameters
    ----------
    text : str
        The case file's text.
    source : str
        Name used in error messages.

    Returns
    -------
    Manipulator

    Raises
    ------
    CaseError
        For any refusal of ``docs/CASE_FORMAT.md``, naming ``source`` and the key.

    See Also
    --------
    load_case : the same from a file.

    Examples
    --------
    >>> from flexmodes import loads_case
    >>> arm = loads_case('''
    ... name = "steel strip"
    ... [material]
    ... youngs_modulus = 210e9
    ... poisson_ratio = 0.3
    ... density = 7800.0
    ... [[links]]
    ... length = 1.0
    ... section = { shape = "rectangle", width = 0.02, thickness = 0.01 }
    ... ''')
    >>> arm.n_links, arm.joints[0].stiffness  # a joint left out is rigid
    (1, None)
    >>> print(f"E I = {arm.links[0].EI:.1f} N m^2, mass {arm.links[0].mass:.3f} kg")
    E I = 350.0 N m^2, mass 1.560 kg
    """
    return _issue(_checked(parse_toml(text, source=source, kind="case file"), source))


def load_case(path: str | Path) -> Manipulator:
    """Read and check a case file.

    Each implausible value (:mod:`flexmodes.plausibility`) is issued as a
    :class:`~flexmodes.errors.PlausibilityWarning` with :func:`warnings.warn`;
    :func:`read_case` returns them instead.

    Parameters
    ----------
    path : str or Path
        A TOML case file.

    Returns
    -------
    Manipulator

    Raises
    ------
    CaseError
        If the file cannot be read, is not valid TOML, or breaks the format.

    Examples
    --------
    >>> from flexmodes import load_case
    >>> from validation.bundled import case_path
    >>> arm = load_case(case_path("two_link_paper"))
    >>> arm.name, arm.n_links, arm.angles_deg
    ('two-link arm (paper)', 2, (0.0, 45.0))
    >>> arm.with_angles([90.0]).angles_deg  # a new posture is a new object
    (0.0, 90.0)
    """
    return _issue(read_case(path))
