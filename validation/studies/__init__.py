"""The validation studies, one module each, and their registry.

A study module holds everything of one study: its specification (a frozen dataclass built
from its table of a study file), the function that runs it on a runner, its tables, its
cross-checks, its figures and the text of its report section; it ends with one
:class:`Study` record named ``STUDY``. The registry finds the modules of this package by
that record, so adding a study is adding one module here.

The report lays the studies out by :attr:`Study.part` (``"inputs"``, ``"results"``, then
``"validation"``) and, within a part, by :attr:`Study.order`, which is also the order in which
they are parsed and run (a study may use the specifications of those before it).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from matplotlib.figure import Figure

from validation.checks import Check
from validation.runner import Runner
from validation.studies.base import StudyReader
from validation.tables import Table

#: The parts of a report, in the order they appear.
PARTS: tuple[str, ...] = ("inputs", "results", "validation")


@dataclass(frozen=True)
class FigurePlan:
    """A figure of a section, drawn only when the report is built.

    Attributes
    ----------
    key : str
        File stem in ``figures/`` (letters, digits, ``_ . -``).
    title, caption : str
    draw : callable
        ``draw() -> Figure``.
    """

    key: str
    title: str
    caption: str
    draw: Callable[[], Figure]


@dataclass(frozen=True)
class SectionPlan:
    """What a study shows: its paragraph, tables, figures and notes.

    Attributes
    ----------
    text : str
    tables : tuple of Table
    figures : tuple of FigurePlan
    notes : tuple of str
    """

    text: str
    tables: tuple[Table, ...]
    figures: tuple[FigurePlan, ...] = ()
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class ParseContext:
    """What a study's parser may use besides its own table.

    Attributes
    ----------
    modes : int
        The study file's default number of modes.
    specs : Mapping
        Study key -> specification of the studies parsed before this one.
    """

    modes: int
    specs: Mapping[str, Any]


@dataclass(frozen=True)
class Study:
    """One study of the registry.

    Attributes
    ----------
    key : str
        Its table name in study files.
    title : str
        The default title of its report section (a study file may set ``title``).
    part : str
        One of :data:`PARTS`.
    order : int
        Parse, run and layout order.
    keys : tuple of str
        The keys its table may have.
    parse : callable
        ``parse(reader, table, context) -> spec``; refuses bad values with the key path.
    run : callable
        ``run(spec, run=runner) -> data``.
    planned : callable
        ``planned(spec) -> int``: the solves it will ask for at most (the progress total).
    checks : callable
        ``checks(data) -> list of Check``.
    section : callable
        ``section(data, checks) -> SectionPlan``.
    """

    key: str
    title: str
    part: str
    order: int
    keys: tuple[str, ...]
    parse: Callable[[StudyReader, Mapping[str, Any], ParseContext], Any]
    run: Callable[..., Any]
    planned: Callable[[Any], int]
    checks: Callable[[Any], list[Check]]
    section: Callable[[Any, Sequence[Check]], SectionPlan]

    def __post_init__(self) -> None:
        if self.part not in PARTS:
            raise ValueError(f"study {self.key!r}: part must be one of {PARTS}; got {self.part!r}")


@cache
def registry() -> Mapping[str, Study]:
    """Every study of this package, key -> :class:`Study`, in :attr:`Study.order`."""
    found = []
    for info in pkgutil.iter_modules(__path__):
        if info.name == "base":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        study = getattr(module, "STUDY", None)
        if isinstance(study, Study):
            found.append(study)
    found.sort(key=lambda s: (s.order, s.key))
    return {s.key: s for s in found}


def study(key: str) -> Study:
    """The registered study ``key``."""
    return registry()[key]


def spec_title(spec: Any, default: str) -> str:
    """The section title a specification asks for, else the study's default."""
    return getattr(spec, "title", "") or default


__all__ = [
    "PARTS",
    "FigurePlan",
    "ParseContext",
    "Runner",
    "SectionPlan",
    "Study",
    "registry",
    "spec_title",
    "study",
]
