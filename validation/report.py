"""The report: every study's section, the cross-checks, provenance; on disk as one folder.

:func:`build_report` turns the data of a suite run into a :class:`Report` (sections with
tables and PNG figures, checks, provenance); :func:`write_report` writes it as

- ``DIR/index.html``: one self-contained page (figures embedded as base64 PNG, styles
  inline, no external resource), readable offline;
- ``DIR/report.md``: the same in Markdown, with the figures as files in ``DIR/figures/``;
- ``DIR/data/``: every table as ``KEY.csv`` and ``KEY.json``, plus ``report.json``.

The layout: the verdict line, then the inputs, the results and the validation detail
(sections in the order of their studies' parts), then the cross-checks with the reason of
each tolerance, failed solves, and provenance last.

Names are data: every text that may come from a case or study file is escaped in HTML (by
Jinja2's autoescape) and in Markdown (:func:`md_escape`, applied to every value the Markdown
template prints), and drawn as plain text in figures (:func:`validation.plotting.figure_png`).

Writing goes through :mod:`validation.folder`: the report folder is always either the
previous report or the new one.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
import platform
import re
import subprocess
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import jinja2

from validation import plotting, tables
from validation.checks import Check
from validation.folder import MARKER, check_target, report_folder
from validation.runner import Progress
from validation.studies import PARTS, registry
from validation.suite import SuiteData
from validation.tables import Table

__all__ = [
    "MARKER",
    "FigureItem",
    "Report",
    "Section",
    "build_report",
    "check_target",
    "git_commit",
    "md_escape",
    "render",
    "suite_checks",
    "write_into",
    "write_report",
]

TEMPLATES_DIR = Path(__file__).resolve().parent / "templates"

#: Headings of the report's parts.
PART_TITLES: Mapping[str, str] = {
    "inputs": "The arms",
    "results": "Results",
    "validation": "Validation detail",
}


@dataclass(frozen=True)
class FigureItem:
    """A figure of the report, already rendered.

    Attributes
    ----------
    key : str
        File stem in ``figures/``.
    title, caption : str
    png : bytes
    """

    key: str
    title: str
    caption: str
    png: bytes

    @property
    def base64(self) -> str:
        """The PNG as base64 text, for a data: URL."""
        return base64.b64encode(self.png).decode("ascii")


@dataclass(frozen=True)
class Section:
    """One study's part of the report.

    Attributes
    ----------
    key, title : str
    part : str
        ``"inputs"``, ``"results"`` or ``"validation"``.
    text : str
        What the study does, in a paragraph.
    run_time_s : float
    tables : tuple of Table
    figures : tuple of FigureItem
    notes : tuple of str
    """

    key: str
    title: str
    part: str
    text: str
    run_time_s: float
    tables: tuple[Table, ...]
    figures: tuple[FigureItem, ...]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Report:
    """Everything a report shows.

    Attributes
    ----------
    title : str
    suite : str
    description : str
    checks : tuple of Check
    summary : Table
    sections : tuple of Section
        In report order (inputs, results, validation).
    failures : Table
        Every failed solve (may have no rows).
    provenance : Mapping
        Versions, git commit, date, run times, machine.
    warnings : tuple of str
        Plausibility warnings of the inputs (shown under the verdict).
    """

    title: str
    suite: str
    description: str
    checks: tuple[Check, ...]
    summary: Table
    sections: tuple[Section, ...]
    failures: Table
    provenance: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        """Every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def parts(self) -> list[tuple[str, str, list[Section]]]:
        """(part, heading, its sections) of every part that has sections."""
        out = []
        for part in PARTS:
            secs = [s for s in self.sections if s.part == part]
            if secs:
                out.append((part, PART_TITLES[part], secs))
        return out

    def all_tables(self) -> list[Table]:
        """The summary, the failures and every section's tables."""
        return [self.summary, self.failures, *(t for s in self.sections for t in s.tables)]

    def all_figures(self) -> list[FigureItem]:
        """Every section's figures."""
        return [f for s in self.sections for f in s.figures]


# --------------------------------------------------------------------------------------------
# Provenance
# --------------------------------------------------------------------------------------------


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def git_commit(folder: Path) -> str:
    """The commit of the checkout holding ``folder``, with ``(modified)`` if the tracked
    files differ from it; ``"unknown (not a git checkout)"`` outside one."""
    try:
        head = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return f"{head} (modified)" if dirty else head


def _relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (reports do not show private paths)."""
    try:
        return str(path.resolve().relative_to(root))
    except ValueError:
        return path.name


def _load() -> str:
    """The 1, 5 and 15 minute load averages (how busy the machine was), or ``unknown``."""
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on Unix
        return "unknown"


def provenance(data: SuiteData, *, jobs: int | None = None) -> dict[str, Any]:
    """Versions of flexmodes, numpy, scipy, exudyn (and friends), the commit, date, times."""
    project = Path(__file__).resolve().parent.parent
    return {
        "versions": {
            name: _version(name)
            for name in ("flexmodes", "numpy", "scipy", "exudyn", "matplotlib", "jinja2")
        },
        "python": platform.python_version(),
        "machine": f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores",
        "load_average": _load(),
        "git_commit": git_commit(project),
        "started": data.started,
        "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "run_time_s": {k: round(v, 3) for k, v in data.run_time_s.items()},
        "total_run_time_s": round(sum(data.run_time_s.values()), 3),
        "jobs": jobs,
        "suite_file": _relative(Path(data.suite.source), project),
    }


# --------------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------------


def _study_checks(data: SuiteData) -> dict[str, list[Check]]:
    return {key: registry()[key].checks(data.data[key]) for key in data.suite.studies()}


def suite_checks(data: SuiteData) -> list[Check]:
    """Every cross-check of a suite run, study by study in registry order."""
    return [c for checks in _study_checks(data).values() for c in checks]


def _plans(data: SuiteData, checks: Mapping[str, list[Check]]) -> dict[str, Any]:
    return {key: registry()[key].section(data.data[key], checks[key]) for key in checks}


def _render_figures(
    plans: Mapping[str, Any], dpi: int, progress: Progress
) -> dict[str, tuple[FigureItem, ...]]:
    total = sum(len(p.figures) for p in plans.values())
    out: dict[str, tuple[FigureItem, ...]] = {}
    with progress.stage("figures", total, unit="figure"):
        for key, plan in plans.items():
            items = []
            for f in plan.figures:
                items.append(
                    FigureItem(f.key, f.title, f.caption, plotting.figure_png(f.draw(), dpi=dpi))
                )
                progress.step()
            out[key] = tuple(items)
    return out


def build_report(
    data: SuiteData,
    *,
    jobs: int | None = None,
    dpi: int = 90,
    progress: Progress | None = None,
) -> Report:
    """Tables, figures, checks and provenance of a suite run.

    Parameters
    ----------
    data : SuiteData
    jobs : int, optional
        Worker processes used (recorded only).
    dpi : int
        Resolution of the PNG figures.
    progress : Progress, optional
        The figures are one stage.
    """
    progress = progress or Progress(enabled=False)
    checks = _study_checks(data)
    plans = _plans(data, checks)
    figures = _render_figures(plans, dpi, progress)
    order = {key: i for i, key in enumerate(registry())}
    keys = sorted(plans, key=lambda k: (PARTS.index(registry()[k].part), order[k]))
    sections = tuple(
        Section(
            key=key,
            title=data.suite.title(key),
            part=registry()[key].part,
            text=plans[key].text,
            run_time_s=data.run_time_s.get(key, math.nan),
            tables=plans[key].tables,
            figures=figures[key],
            notes=plans[key].notes,
        )
        for key in keys
    )
    all_checks = tuple(c for key in keys for c in checks[key])
    return Report(
        title=f"flexmodes report: {data.suite.name}",
        suite=data.suite.name,
        description=data.suite.description,
        checks=all_checks,
        summary=tables.summary_table(all_checks),
        sections=sections,
        failures=tables.failures_table(data.failures()),
        provenance=provenance(data, jobs=jobs),
        warnings=data.suite.warnings,
    )


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _json_cell(v: Any) -> Any:
    if isinstance(v, float):
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
    return v


def _csv_cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def _write_table(table: Table, folder: Path) -> None:
    with open(folder / f"{table.key}.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(table.columns)
        w.writerows([_csv_cell(v) for v in row] for row in table.rows)
    doc = {
        "key": table.key,
        "title": table.title,
        "caption": table.caption,
        "columns": list(table.columns),
        "rows": [[_json_cell(v) for v in row] for row in table.rows],
    }
    (folder / f"{table.key}.json").write_text(
        json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8"
    )


class _Raw(str):
    """Text the Markdown template prints as it is (our own markup, file names)."""


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]+")
_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+!|~$])")


def md_escape(value: Any) -> str:
    """``value`` as literal text in Markdown, also inside a table cell.

    Control characters (newlines among them, which could start a heading or end a table
    row) become one space; ``& < >`` become HTML entities (no tag or entity of a name can
    reach a Markdown renderer's HTML); Markdown's punctuation (emphasis, links, code, the
    table's ``|``, ``$`` of math extensions) is backslash-escaped.
    """
    if isinstance(value, _Raw):
        return str(value)
    text = _CONTROL.sub(" ", str(value))
    text = html.escape(text, quote=False)
    return _MD_SPECIAL.sub(r"\\\1", text)


def _finalize(value: Any) -> Any:
    return md_escape(value) if isinstance(value, str) and not isinstance(value, _Raw) else value


def _number(v: float, spec: str = ".3g") -> str:
    return "–" if not math.isfinite(v) else tables.format_cell(float(v), spec)


def _environment(markdown: bool) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES_DIR)),
        autoescape=not markdown,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        finalize=_finalize if markdown else None,
    )
    env.filters["raw"] = _Raw
    env.filters["seconds"] = lambda s: "–" if not math.isfinite(s) else f"{s:.1f} s"
    env.filters["num"] = _number
    env.filters["anchor"] = lambda s: re.sub(r"[^A-Za-z0-9_-]+", "-", str(s))
    return env


def render(report: Report) -> tuple[str, str]:
    """The report as (HTML page, Markdown page)."""
    context = {"r": report, "fold_rows": tables.FOLD_ROWS}
    return (
        _environment(False).get_template("index.html.j2").render(context),
        _environment(True).get_template("report.md.j2").render(context),
    )


def _report_json(report: Report) -> dict[str, Any]:
    return {
        "suite": report.suite,
        "passed": report.passed,
        "checks": [
            {
                "study": c.study,
                "name": c.name,
                "quantity": c.quantity,
                "sense": c.sense,
                "tolerance": c.tolerance,
                "reason": c.reason,
                "value": _json_cell(c.value),
                "worst_case": c.worst_case,
                "compared": c.compared,
                "failures": list(c.failures),
                "exceptions": c.exceptions,
                "passed": c.passed,
            }
            for c in report.checks
        ],
        "provenance": report.provenance,
    }


def file_count(report: Report) -> int:
    """Files a report folder holds (the progress total of writing it)."""
    return len(report.all_figures()) + 2 * len(report.all_tables()) + 4


def write_into(report: Report, folder: Path, progress: Progress) -> None:
    """Write every file of ``report`` into the empty folder ``folder``."""
    html_page, md_page = render(report)
    (folder / "figures").mkdir()
    data = folder / "data"
    data.mkdir()
    for fig in report.all_figures():
        (folder / "figures" / f"{fig.key}.png").write_bytes(fig.png)
        progress.step()
    for table in report.all_tables():
        _write_table(table, data)
        progress.step(2)
    (data / "report.json").write_text(
        json.dumps(_report_json(report), indent=1, allow_nan=False), encoding="utf-8"
    )
    (folder / "index.html").write_text(html_page, encoding="utf-8")
    (folder / "report.md").write_text(md_page, encoding="utf-8")
    progress.step(3)


def write_report(report: Report, out: str | Path, *, progress: Progress | None = None) -> Path:
    """Write ``report`` into folder ``out``, replacing an earlier report there atomically.

    Everything is written into a temporary folder beside ``out`` which then takes the old
    report's place in one step (:mod:`validation.folder`); any failure before that leaves
    ``out`` as it was and removes the temporary folder.

    Parameters
    ----------
    report : Report
    out : path
        The report folder; it must not exist, be empty, or hold an earlier report.
    progress : Progress, optional
        Writing is one stage.

    Returns
    -------
    Path
        The report folder.

    Raises
    ------
    flexmodes.errors.CaseError
        If ``out`` is a file, a folder with other content, not writable, or another run is
        writing into it.
    """
    progress = progress or Progress(enabled=False)
    with report_folder(out) as target:
        with progress.stage("writing", file_count(report), unit="file"):
            return target.publish(lambda folder: write_into(report, folder, progress))
