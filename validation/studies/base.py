"""What every study shares: reading its table of a study file, the variants it solves, and
turning outcomes into arrays.

:class:`StudyReader` validates the values of a study file the way case files are validated:
a refused value raises :class:`~flexmodes.errors.CaseError` naming the file, the key path
(for example ``joint_stiffness.postures[1]``), what was found and what is allowed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from flexmodes.cases import read_case
from flexmodes.errors import CaseError
from flexmodes.model import Manipulator
from flexmodes.results import ModalResult
from validation.bundled import cases_dir
from validation.runner import Failure, Outcome


def _shown(value: Any) -> str:
    """A found value for a message: short, one line."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


# a name of a closed set (a theory, a solver): the choices return that set's type
_Name = TypeVar("_Name", bound=str)


class StudyReader:
    """Reads the values of one study file, naming the file and key path in every refusal.

    Parameters
    ----------
    source : str
        The study file's name, for messages.
    folder : Path
        Where relative case paths are looked up first (then the bundled cases).
    """

    def __init__(self, source: str, folder: Path) -> None:
        self.source = source
        self.folder = folder
        self._cases: dict[Path, Manipulator] = {}
        #: The plausibility warnings of the case files read (each once).
        self.warnings: list[str] = []

    def fail(self, key: str, found: str, allowed: str) -> CaseError:
        """The refusal of ``key``."""
        return CaseError(self.source, key, found, allowed)

    def table(self, doc: Mapping[str, Any], name: str, keys: Sequence[str]) -> Mapping[str, Any]:
        """``doc[name]`` as a table whose keys are all in ``keys``."""
        t = doc[name]
        if not isinstance(t, Mapping):
            raise self.fail(name, _shown(t), "a table")
        for k in t:
            if k not in keys:
                raise self.fail(f"{name}.{k}", "an unknown key", "one of " + ", ".join(keys))
        return t

    def case(self, t: Mapping[str, Any], key: str, name: str = "case") -> Manipulator:
        """The case file named by ``t[name]`` (beside the study file, or a bundled one)."""
        if name not in t:
            raise self.fail(f"{key}.{name}", "nothing (the key is missing)", "a case file name")
        return self.case_named(t[name], f"{key}.{name}")

    def case_named(self, value: Any, key: str) -> Manipulator:
        """The case file ``value`` (a path string)."""
        if not isinstance(value, str) or not value:
            raise self.fail(key, _shown(value), "a case file name (a string)")
        bundled = cases_dir()
        for folder in (self.folder, bundled):
            path = (folder / value).resolve()
            if path.is_file():
                if path not in self._cases:
                    loaded = read_case(path)
                    self._cases[path] = loaded.manipulator
                    self.warnings.extend(str(w) for w in loaded.warnings)
                return self._cases[path]
        raise self.fail(key, _shown(value), "a case file beside the study file or a bundled one")

    def text(self, t: Mapping[str, Any], name: str, key: str, default: str) -> str:
        """An optional string."""
        v = t.get(name, default)
        if not isinstance(v, str):
            raise self.fail(_join(key, name), _shown(v), "a string")
        return v

    def flag(self, t: Mapping[str, Any], name: str, key: str, default: bool) -> bool:
        """An optional boolean."""
        v = t.get(name, default)
        if not isinstance(v, bool):
            raise self.fail(_join(key, name), _shown(v), "true or false")
        return v

    def number(
        self,
        t: Mapping[str, Any],
        name: str,
        key: str,
        default: float,
        *,
        above: float = -math.inf,
        below: float = math.inf,
    ) -> float:
        """An optional finite number in (above, below)."""
        v = t.get(name, default)
        if not _is_number(v) or not math.isfinite(v) or not above < v < below:
            raise self.fail(_join(key, name), _shown(v), _range_text(above, below))
        return float(v)

    def integer(self, t: Mapping[str, Any], name: str, key: str, default: int, low: int) -> int:
        """An optional integer >= low."""
        v = t.get(name, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise self.fail(_join(key, name), _shown(v), f"an integer >= {low}")
        return v

    def numbers(
        self,
        t: Mapping[str, Any],
        name: str,
        key: str,
        default: Sequence[float] | None = None,
        *,
        above: float = -math.inf,
    ) -> tuple[float, ...]:
        """A non-empty list of finite numbers > ``above``."""
        v = t.get(name, None if default is None else list(default))
        path = _join(key, name)
        if v is None:
            raise self.fail(path, "nothing (the key is missing)", "a list of numbers")
        if not isinstance(v, list) or not v:
            raise self.fail(path, _shown(v), "a non-empty list of finite numbers")
        for i, x in enumerate(v):
            if not _is_number(x) or not math.isfinite(x) or not x > above:
                raise self.fail(f"{path}[{i}]", _shown(x), _range_text(above, math.inf))
        return tuple(float(x) for x in v)

    def integers(
        self, t: Mapping[str, Any], name: str, key: str, default: Sequence[int], low: int
    ) -> tuple[int, ...]:
        """A non-empty list of integers >= low."""
        v = t.get(name, list(default))
        path = _join(key, name)
        if not isinstance(v, list) or not v:
            raise self.fail(path, _shown(v), f"a non-empty list of integers >= {low}")
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, int) or x < low:
                raise self.fail(f"{path}[{i}]", _shown(x), f"an integer >= {low}")
        return tuple(v)

    def posture(self, value: Any, key: str, base: Manipulator) -> tuple[float, ...]:
        """One posture: theta_2 ... theta_n of ``base``, finite, degrees."""
        want = base.n_links - 1
        if want == 0:
            allowed = "an empty list (a one-link arm has no angle to set)"
        elif want == 1:
            allowed = "a list of 1 finite angle in degrees (theta_2)"
        else:
            allowed = f"a list of {want} finite angles in degrees (theta_2 ... theta_{want + 1})"
        if not isinstance(value, list) or len(value) != want:
            raise self.fail(key, _shown(value), allowed)
        for i, x in enumerate(value):
            if not _is_number(x) or not math.isfinite(x):
                raise self.fail(f"{key}[{i}]", _shown(x), "a finite angle in degrees")
        return tuple(float(x) for x in value)

    def postures(
        self,
        t: Mapping[str, Any],
        key: str,
        base: Manipulator,
        name: str = "postures",
        default: Sequence[Sequence[float]] | None = None,
    ) -> tuple[tuple[float, ...], ...]:
        """A non-empty list of postures (see :meth:`posture`)."""
        v = t.get(name, None if default is None else [list(p) for p in default])
        path = _join(key, name)
        if not isinstance(v, list) or not v:
            raise self.fail(path, _shown(v), "a non-empty list of postures (lists of angles)")
        return tuple(self.posture(p, f"{path}[{i}]", base) for i, p in enumerate(v))

    def choices(
        self,
        t: Mapping[str, Any],
        name: str,
        key: str,
        allowed: Sequence[_Name],
        default: Sequence[_Name],
    ) -> tuple[_Name, ...]:
        """A non-empty list of distinct names from ``allowed``."""
        v = t.get(name, list(default))
        ok = isinstance(v, list) and v and all(x in allowed for x in v) and len(set(v)) == len(v)
        if not ok:
            raise self.fail(
                _join(key, name), _shown(v), "a non-empty list of distinct: " + ", ".join(allowed)
            )
        return tuple(v)

    def choice(
        self, t: Mapping[str, Any], name: str, key: str, allowed: Sequence[_Name], default: _Name
    ) -> _Name:
        """One name from ``allowed``."""
        v = t.get(name, default)
        if v not in allowed:
            raise self.fail(_join(key, name), _shown(v), "one of " + ", ".join(allowed))
        return v


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _range_text(above: float, below: float) -> str:
    if math.isinf(above) and math.isinf(below):
        return "a finite number"
    if math.isinf(below):
        return f"a finite number > {above:g}"
    if math.isinf(above):
        return f"a finite number < {below:g}"
    return f"a number in ({above:g}, {below:g})"


# --------------------------------------------------------------------------------------------
# Variants and outcomes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """One manipulator of a study: a case, thickened, in a posture.

    Attributes
    ----------
    manipulator : Manipulator
        The thickened manipulator in its posture.
    thickening : float
        Factor applied to every link's in-plane thickness.
    angles_deg : tuple of float
        (theta_2, ..., theta_n), degrees.
    """

    manipulator: Manipulator
    thickening: float
    angles_deg: tuple[float, ...]

    @property
    def posture_text(self) -> str:
        """``(45, 90)``: theta_2 ... theta_n in degrees."""
        return "(" + ", ".join(f"{a:g}" for a in self.angles_deg) + ")"

    @property
    def label(self) -> str:
        """Short text naming the variant, e.g. ``two-link arm (paper) x10 at (45)``."""
        thick = "" if self.thickening == 1 else f" x{self.thickening:g}"
        return f"{self.manipulator.name}{thick} at {self.posture_text}"

    @property
    def min_depth(self) -> float:
        """h, the smallest in-plane depth of the links, m."""
        return min(float(link.section.depth) for link in self.manipulator.links)

    @property
    def slenderness_first(self) -> float:
        """L1 / h, h the smallest in-plane link depth (the paper's table headers)."""
        return self.manipulator.links[0].length / self.min_depth

    @property
    def slenderness_total(self) -> float:
        """LT / h, LT the total length."""
        return self.manipulator.total_length / self.min_depth


def make_variant(base: Manipulator, thickening: float, angles_deg: Sequence[float]) -> Variant:
    """``base`` thickened by ``thickening`` in the posture ``angles_deg`` (theta_2 ...)."""
    m = base if thickening == 1 else base.thickened(thickening)
    return Variant(
        m.with_angles(list(angles_deg)), float(thickening), tuple(map(float, angles_deg))
    )


def slenderness(variants: Sequence[Variant], per_thickening: int) -> np.ndarray:
    """(L1 / h, LT / h) of each thickening, shape (n_thickenings, 2), from variants listed
    thickening-major with ``per_thickening`` postures each."""
    first = variants[::per_thickening]
    return np.array([[v.slenderness_first, v.slenderness_total] for v in first])


def file_key(text: str) -> str:
    """``text`` as a safe file stem and HTML anchor (letters, digits, ``_ . -``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"


def posture_key(angles: Sequence[float]) -> str:
    """``(45, -90)`` as ``45_m90``, for file names."""
    return "_".join(f"{a:g}" for a in angles).replace("-", "m") or "none"


def postures_text(postures: Sequence[Sequence[float]]) -> str:
    """``((0,), (45,))`` as ``(0), (45)``."""
    return ", ".join("(" + ", ".join(f"{a:g}" for a in p) + ")" for p in postures)


def frequencies(outcome: Outcome, modes: int) -> np.ndarray:
    """Frequencies of an outcome padded with NaN to ``modes`` (all NaN for a failure)."""
    out = np.full(modes, np.nan)
    if isinstance(outcome, ModalResult):
        f = outcome.frequencies_hz[:modes]
        out[: len(f)] = f
    return out


def failures(outcomes: Sequence[Any]) -> tuple[Failure, ...]:
    """The failures among ``outcomes``, each once (a cached task fails once)."""
    return tuple(dict.fromkeys(o for o in outcomes if isinstance(o, Failure)))


def elapsed(outcomes: Sequence[Any]) -> float:
    """Sum of the solvers' own wall times, s."""
    return float(sum(getattr(o, "elapsed_s", 0.0) for o in outcomes))


def accuracy_text(outcome: Outcome) -> tuple[str, ...]:
    """The accuracy warnings a solver put into its result (none for a failure)."""
    if isinstance(outcome, ModalResult) and outcome.accuracy is not None:
        return tuple(outcome.accuracy.warnings)
    return ()
