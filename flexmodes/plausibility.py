"""Plausibility of a manipulator's inputs: values outside the physical range of structural
materials and arms, and the unit mistake that most likely produced them.

Nothing here refuses: a soft foam link or a 200 m boom may be meant. Each implausible value
gives one :class:`~flexmodes.errors.PlausibilityWarning` that names the key, what was found,
the plausible range and the likely mistake (``E = 210`` looks like GPa; every length in mm
gives links hundreds of metres long). The ranges are documented in ``docs/CASE_FORMAT.md``
("Plausible values"); a test there keeps the two in step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from flexmodes.errors import PlausibilityWarning
from flexmodes.model import Custom, Link, Manipulator, Material


@dataclass(frozen=True)
class Range:
    """A plausible closed range [low, high] of one kind of input.

    Attributes
    ----------
    low, high : float
        Bounds, in ``unit``.
    unit : str
    why : str
        What the bounds are, for the message.
    """

    low: float
    high: float
    unit: str
    why: str

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in [low, high]."""
        return self.low <= value <= self.high

    def text(self) -> str:
        """ "1e6 to 1e12 Pa (why)"."""
        return f"{number(self.low)} to {number(self.high)} {self.unit} ({self.why})"


def number(value: float) -> str:
    """``value`` to 4 significant digits for people: 15000, 0.000609, 3e5, 2.1e11, 7e-5."""
    rounded = float(f"{value:.4g}")
    if rounded == 0.0 or 1e-4 <= abs(rounded) < 1e5:
        return f"{rounded:.10g}"
    mantissa, exponent = f"{rounded:.4g}".split("e")
    return f"{mantissa}e{int(exponent)}"


#: Young's modulus E: from soft elastomers to diamond.
YOUNGS_MODULUS = Range(1e6, 1e12, "Pa", "structural materials, from elastomers to diamond")
#: Shear modulus G: G = E / (2 (1 + nu)) with E in its range.
SHEAR_MODULUS = Range(3e5, 1e12, "Pa", "structural materials, from elastomers to diamond")
#: Density rho: from rigid foams to osmium (22 600 kg/m^3).
DENSITY = Range(10.0, 25000.0, "kg/m^3", "from rigid foams to osmium")
#: Link length L.
LENGTH = Range(1e-3, 100.0, "m", "links of arms, from 1 mm to 100 m")
#: Section dimensions (width, thickness, diameter, wall): thinner than a foil or wider than
#: a bridge girder is a unit mistake.
SECTION_SIZE = Range(1e-5, 10.0, "m", "section dimensions, from 10 um to 10 m")
#: Smallest slenderness L/h for which a link is a beam; below it the stress field is not that
#: of a beam (Timoshenko's theory itself is in doubt below L/h of about 5).
MIN_SLENDERNESS = 5.0
#: Largest ratio of a link's tip mass to the link's own mass, M_i / (rho S L)_i.
MAX_BODY_MASS_RATIO = 1000.0
#: Largest ratio of a link's tip inertia to the link's own mass times its length squared,
#: J_i / (rho S L^3)_i (the link's own inertia about its end is a third of that).
MAX_BODY_INERTIA_RATIO = 1000.0

# the unit mistakes that a value below (above) its range most likely is: a factor that turns
# the value into SI and the unit it was written in; the first that lands in range is named
_E_BELOW = ((1e9, "GPa"), (1e6, "MPa"), (1e3, "kPa"))
_DENSITY_BELOW = ((1e3, "g/cm^3"), (1e12, "t/mm^3 (the mm-t-s system of FE codes)"))
_LENGTH_ABOVE = ((1e-3, "mm"),)
_MASS_ABOVE = ((1e-3, "g"),)
_INERTIA_ABOVE = ((1e-6, "kg mm^2"), (1e-4, "kg cm^2"), (1e-7, "g cm^2"))


class KeyPaths(NamedTuple):
    """Where a link's material and section were given in its case file.

    Attributes
    ----------
    material : str
        ``"material"`` for the file's default table, ``"links[i].material"`` for the link's own.
    section : str
        ``"section"`` or ``"links[i].section"``.
    """

    material: str
    section: str


def default_key_paths(n_links: int) -> tuple[KeyPaths, ...]:
    """Key paths of a manipulator built in Python: every link its own material and section."""
    return tuple(KeyPaths(f"links[{i}].material", f"links[{i}].section") for i in range(n_links))


def _mistake(value: float, rng: Range, mistakes: Sequence[tuple[float, str]]) -> str | None:
    for factor, unit in mistakes:
        if rng.contains(value * factor):
            v, si = number(value), number(value * factor)
            return f"{v} looks like {unit} ({v} {unit.split()[0]} = {si} {rng.unit})"
    return None


def _check_range(
    source: str,
    key: str,
    value: float,
    rng: Range,
    *,
    below: Sequence[tuple[float, str]] = (),
    above: Sequence[tuple[float, str]] = (),
    otherwise: str,
) -> PlausibilityWarning | None:
    if rng.contains(value):
        return None
    hint = _mistake(value, rng, below if value < rng.low else above)
    return PlausibilityWarning(
        source, key, f"{number(value)} {rng.unit}", rng.text(), hint or otherwise
    )


def _material(source: str, key: str, m: Material) -> list[PlausibilityWarning]:
    out = [
        _check_range(
            source,
            f"{key}.youngs_modulus",
            m.youngs_modulus,
            YOUNGS_MODULUS,
            below=_E_BELOW,
            otherwise="check its unit (Pa) and exponent",
        ),
        _check_range(
            source,
            f"{key}.density",
            m.density,
            DENSITY,
            below=_DENSITY_BELOW,
            otherwise="check its unit (kg/m^3) and exponent",
        ),
    ]
    if m.shear_modulus is not None:
        out.append(
            _check_range(
                source,
                f"{key}.shear_modulus",
                m.shear_modulus,
                SHEAR_MODULUS,
                below=_E_BELOW,
                otherwise="check its unit (Pa) and exponent",
            )
        )
        nu = m.nu
        # only when both moduli are plausible on their own: else their warnings say more
        plausible_moduli = out[-1] is None and YOUNGS_MODULUS.contains(m.youngs_modulus)
        if plausible_moduli and not -1.0 < nu < 0.5:
            out.append(
                PlausibilityWarning(
                    source,
                    f"{key}.shear_modulus",
                    f"E / (2 G) - 1 = Poisson's ratio {number(nu)}",
                    "a Poisson's ratio in (-1, 0.5) (an isotropic material)",
                    "are E and G in the same unit (Pa)?",
                )
            )
    return [w for w in out if w is not None]


def _section(source: str, key: str, link: Link) -> list[PlausibilityWarning]:
    out = []
    for name, value in _section_sizes(link):
        w = _check_range(
            source,
            f"{key}.{name}",
            value,
            SECTION_SIZE,
            above=_LENGTH_ABOVE,
            otherwise="check its unit (m)",
        )
        if w is not None:
            out.append(w)
    return out


def _section_sizes(link: Link) -> list[tuple[str, float]]:
    if isinstance(link.section, Custom):
        return []
    names = ("width", "thickness", "diameter", "wall")
    return [(n, float(getattr(link.section, n))) for n in names if hasattr(link.section, n)]


def _mass_is_plausible(link: Link) -> bool:
    return (
        DENSITY.contains(link.rho)
        and LENGTH.contains(link.length)
        and all(SECTION_SIZE.contains(v) for _, v in _section_sizes(link))
    )


def _body(
    source: str,
    key: str,
    value: float,
    unit: str,
    *,
    scale: float,
    bound: float,
    against: str,
    mistakes: Sequence[tuple[float, str]],
) -> PlausibilityWarning | None:
    """A tip body's mass or inertia over ``bound`` times ``scale`` (the link's own mass, or
    that times its length squared, described by ``against``)."""
    limit = bound * scale
    if value <= limit:
        return None
    hint = f"check its unit ({unit})"
    for factor, written in mistakes:
        if value * factor <= limit:
            v = number(value)
            hint = f"{v} looks like {written} ({v} {written} = {number(value * factor)} {unit})"
            break
    return PlausibilityWarning(
        source,
        key,
        f"{number(value)} {unit}, {number(value / scale)} times {against}",
        f"at most {number(bound)} times that",
        hint,
    )


def _link(source: str, i: int, link: Link) -> list[PlausibilityWarning]:
    key = f"links[{i}]"
    out = []
    w = _check_range(
        source,
        f"{key}.length",
        link.length,
        LENGTH,
        above=_LENGTH_ABOVE,
        otherwise="check its unit (m)",
    )
    if w is not None:
        out.append(w)
    if link.slenderness < MIN_SLENDERNESS:
        out.append(
            PlausibilityWarning(
                source,
                key,
                f"L/h = {number(link.slenderness)} (length {number(link.length)} m, in-plane "
                f"depth {number(link.section.depth)} m)",
                f"L/h >= {number(MIN_SLENDERNESS)} (a beam)",
                "beam theory is in doubt for a link this stubby; are length and section "
                "both in m, and is the thickness the in-plane depth?",
            )
        )
    if not _mass_is_plausible(link):
        # the link's own mass is suspect, and its warning says why: a ratio to it would
        # only blame the body
        return out
    mass = link.mass
    scale = mass * link.length**2
    for w in (
        _body(
            source,
            f"{key}.tip_mass",
            link.tip_mass,
            "kg",
            scale=mass,
            bound=MAX_BODY_MASS_RATIO,
            against=f"the link's own mass ({number(mass)} kg)",
            mistakes=_MASS_ABOVE,
        ),
        _body(
            source,
            f"{key}.tip_inertia",
            link.tip_inertia,
            "kg m^2",
            scale=scale,
            bound=MAX_BODY_INERTIA_RATIO,
            against=f"the link's mass times its length squared ({number(scale)} kg m^2)",
            mistakes=_INERTIA_ABOVE,
        ),
    ):
        if w is not None:
            out.append(w)
    return out


def plausibility_warnings(
    manipulator: Manipulator,
    *,
    source: str = "<model>",
    key_paths: Sequence[KeyPaths] | None = None,
) -> tuple[PlausibilityWarning, ...]:
    """Every implausible input of ``manipulator``, one warning per key.

    Parameters
    ----------
    manipulator : Manipulator
    source : str
        The file name, for the messages.
    key_paths : sequence of KeyPaths, optional
        Where each link's material and section were given (one per link); a table shared by
        several links is checked once, under its own key. Default:
        :func:`default_key_paths`.

    Returns
    -------
    tuple of PlausibilityWarning
        In the order of the file: materials and sections first as they are met, then each
        link's length, slenderness and tip body.
    """
    paths = tuple(key_paths) if key_paths is not None else default_key_paths(manipulator.n_links)
    if len(paths) != manipulator.n_links:
        raise ValueError(
            f"key_paths: expected one per link ({manipulator.n_links}); got {len(paths)}"
        )
    seen: set[str] = set()
    out: list[PlausibilityWarning] = []
    for i, (link, where) in enumerate(zip(manipulator.links, paths, strict=True)):
        if where.material not in seen:
            seen.add(where.material)
            out.extend(_material(source, where.material, link.material))
        if where.section not in seen:
            seen.add(where.section)
            out.extend(_section(source, where.section, link))
        out.extend(_link(source, i, link))
    return tuple(out)
