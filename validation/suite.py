"""Study files (TOML) in, a suite of study specifications out; running a suite.

A study file declares which studies a report runs and on what (the format is documented in
``docs/STUDY_FORMAT.md``): a few top-level keys and one table per study, named by the
study's key in the registry (:mod:`validation.studies`). The bundled ones are
``validation/suites/default.toml`` (everything the default report shows) and ``quick.toml`` (a
reduced grid for the tests and CI); ``--suite`` takes such a name or the path of any study
file. Case paths in a study file are taken relative to the study file's folder first, then
to the bundled cases.

Every value is validated before anything runs: a refused study file raises
:class:`~flexmodes.errors.CaseError` naming the file, the key path, what was found and what
is allowed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flexmodes.errors import CaseError
from flexmodes.tomlfile import read_toml
from validation.bundled import SUITES_DIR, suite_names
from validation.runner import Failure, Progress, Runner, serial_runner
from validation.studies import ParseContext, Study, registry
from validation.studies.base import StudyReader

#: Top-level keys of a study file besides the study tables.
TOP_KEYS = ("name", "description", "modes")
#: Keys every study table may have besides its own.
COMMON_KEYS = ("title",)


@dataclass(frozen=True)
class Suite:
    """The studies of one report.

    Attributes
    ----------
    name, description : str
    source : str
        The study file it was read from (or what built it).
    specs : Mapping
        Study key -> specification, in registry order.
    titles : Mapping
        Study key -> section title asked for by the file (absent: the study's default).
    warnings : tuple of str
        The plausibility warnings of its case files (values outside the range of structural
        materials and arms, see ``docs/CASE_FORMAT.md``).
    """

    name: str
    description: str
    source: str
    specs: Mapping[str, Any] = field(default_factory=dict)
    titles: Mapping[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def studies(self) -> list[str]:
        """Keys of the declared studies, in registry order."""
        return [k for k in registry() if k in self.specs]

    def spec(self, key: str) -> Any:
        """The specification of study ``key`` (None if it is not declared)."""
        return self.specs.get(key)

    def title(self, key: str) -> str:
        """The section title of study ``key``."""
        return self.titles.get(key) or registry()[key].title

    def planned(self, key: str) -> int:
        """The solves study ``key`` plans at most (its progress total)."""
        return registry()[key].planned(self.specs[key])


@dataclass(frozen=True)
class SuiteData:
    """The data of every study of a suite, with run times.

    Attributes
    ----------
    suite : Suite
    data : Mapping
        Study key -> its data.
    run_time_s : Mapping
        Study key -> wall time, s.
    started : str
        ISO 8601 time the run started (UTC).
    """

    suite: Suite
    data: Mapping[str, Any]
    run_time_s: Mapping[str, float]
    started: str

    def __getattr__(self, name: str) -> Any:
        # ``data.theories`` for ``data.data["theories"]`` (None when not declared)
        if name in registry():
            return self.data.get(name)
        raise AttributeError(name)

    def failures(self) -> list[Failure]:
        """Every failed solve of every study, each once."""
        out: dict[Failure, None] = {}
        for d in self.data.values():
            out.update(dict.fromkeys(d.failures))
        return list(out)


# --------------------------------------------------------------------------------------------
# Reading study files
# --------------------------------------------------------------------------------------------


def _check_top_level(reader: StudyReader, doc: Mapping[str, Any]) -> None:
    allowed = (*TOP_KEYS, *registry())
    for k in doc:
        if k not in allowed:
            raise reader.fail(k, "an unknown key", "one of " + ", ".join(allowed))


def _parse_study(
    reader: StudyReader, study: Study, doc: Mapping[str, Any], ctx: ParseContext
) -> tuple[Any, str]:
    table = reader.table(doc, study.key, (*study.keys, *COMMON_KEYS))
    title = reader.text(table, "title", study.key, "")
    return study.parse(reader, table, ctx), title


def parse_suite(doc: Mapping[str, Any], *, source: str, folder: Path) -> Suite:
    """Build a :class:`Suite` from a parsed study file (see ``docs/STUDY_FORMAT.md``).

    Parameters
    ----------
    doc : Mapping
        The parsed TOML document.
    source : str
        Its file name, for messages.
    folder : Path
        Where its relative case paths are looked up first.

    Raises
    ------
    flexmodes.errors.CaseError
        For any refused value, naming ``source`` and the key path.
    """
    reader = StudyReader(source, folder)
    _check_top_level(reader, doc)
    name = reader.text(doc, "name", "", Path(source).stem)
    description = reader.text(doc, "description", "", "")
    modes = reader.integer(doc, "modes", "", 10, 1)
    specs: dict[str, Any] = {}
    titles: dict[str, str] = {}
    for key, study in registry().items():
        if key in doc:
            ctx = ParseContext(modes=modes, specs=dict(specs))
            specs[key], titles[key] = _parse_study(reader, study, doc, ctx)
    if not specs:
        raise reader.fail("", "no study table", "at least one of: " + ", ".join(registry()))
    return Suite(
        name,
        description,
        source,
        specs,
        {k: v for k, v in titles.items() if v},
        tuple(dict.fromkeys(reader.warnings)),
    )


def suite_file(name_or_path: str | Path) -> Path:
    """The study file of a bundled suite name, or the path given.

    Raises
    ------
    flexmodes.errors.CaseError
        If it names neither a bundled suite nor an existing file.
    """
    text = str(name_or_path)
    path = Path(text)
    if text in suite_names() and not path.is_file():
        return SUITES_DIR / f"{text}.toml"
    if not path.exists():
        raise CaseError(
            text,
            "",
            "no such study file",
            f"a bundled suite ({', '.join(suite_names())}) or the path of a study file",
        )
    return path


def load_suite(name_or_path: str | Path) -> Suite:
    """Read a study file: a bundled suite name (``default``, ``quick``) or a path.

    Raises
    ------
    flexmodes.errors.CaseError
        For a missing or invalid study file, naming the file and key.
    """
    path = suite_file(name_or_path)
    doc = read_toml(path, kind="study file")
    return parse_suite(doc, source=str(path), folder=path.parent)


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------


def run_suite(
    suite: Suite,
    *,
    run: Runner | None = None,
    progress: Progress | None = None,
    on_study: Callable[[str], None] | None = None,
) -> SuiteData:
    """Run every declared study of ``suite`` in registry order.

    Parameters
    ----------
    suite : Suite
    run : Runner, optional
        Default: serially in this process. Pass one runner to share its cache across studies.
    progress : Progress, optional
        One stage per study, its total the solves the study plans.
    on_study : callable, optional
        Called with each study's key before it runs.

    Returns
    -------
    SuiteData
    """
    progress = progress or Progress(enabled=False)
    run = run or serial_runner(progress)
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    data: dict[str, Any] = {}
    times: dict[str, float] = {}
    for key in suite.studies():
        if on_study is not None:
            on_study(key)
        t0 = time.perf_counter()
        with progress.stage(suite.title(key), suite.planned(key)):
            data[key] = registry()[key].run(suite.specs[key], run=run)
        times[key] = time.perf_counter() - t0
    return SuiteData(suite=suite, data=data, run_time_s=times, started=started)
