"""The report writer on the quick suite: what it writes, that the HTML stands alone, and that
writing is atomic (a failure midway leaves the previous report as it was)."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

import validation.report as report_module
from flexmodes.errors import CaseError
from validation.folder import MARKER
from validation.report import git_commit, md_escape, write_report


def _folders(parent: Path) -> list[str]:
    """The folders beside a report (its lock file, .NAME.lock, stays: see validation.folder)."""
    return sorted(p.name for p in parent.iterdir() if p.is_dir())


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_the_report_has_pages_figures_and_every_table_as_csv_and_json(quick_report):
    report, folder = quick_report
    assert (folder / "index.html").is_file() and (folder / "report.md").is_file()
    for table in report.all_tables():
        with open(folder / "data" / f"{table.key}.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == list(table.columns)
        assert len(rows) == len(table.rows) + 1
        doc = json.loads((folder / "data" / f"{table.key}.json").read_text())
        assert doc["columns"] == list(table.columns) and len(doc["rows"]) == len(table.rows)
    summary = json.loads((folder / "data" / "report.json").read_text())
    assert len(summary["checks"]) == len(report.checks) > 0
    md = (folder / "report.md").read_text()
    figures = [f for s in report.sections for f in s.figures]
    assert figures
    for fig in figures:
        assert f"](figures/{fig.key}.png)" in md
        assert (folder / "figures" / f"{fig.key}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_summary_comes_first_with_tolerances_and_provenance(quick_report):
    report, folder = quick_report
    html = (folder / "index.html").read_text()
    md = (folder / "report.md").read_text()
    # results first, then the validation detail, the cross-checks, and provenance last
    assert html.index('id="model-study"') < html.index('id="theories-study"')
    assert html.index('id="theories-study"') < html.index('id="convergence-study"')
    assert html.index('id="convergence-study"') < html.index('id="summary"')
    assert html.index('id="summary"') < html.index('id="provenance"')
    assert md.index("## Results") < md.index("## Validation detail") < md.index("## Cross-checks")
    assert md.index("## Cross-checks") < md.index("## Provenance")
    for check in report.checks:
        assert md_escape(check.name) in md and md_escape(check.reason) in md
    prov = report.provenance
    assert set(prov["versions"]) >= {"flexmodes", "numpy", "scipy", "exudyn"}
    assert prov["git_commit"]
    assert set(prov["run_time_s"]) == {s.key for s in report.sections}
    for name in ("numpy", "scipy", "exudyn", "git commit", "run time: theories"):
        assert name in html


def test_the_html_page_needs_nothing_from_outside(quick_report):
    report, folder = quick_report
    html = (folder / "index.html").read_text()
    n_figures = sum(len(s.figures) for s in report.sections)
    sources = re.findall(r'<img[^>]*\bsrc="([^"]*)"', html)
    assert len(sources) == n_figures
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    # no scripts, style sheets or fonts fetched from anywhere
    assert not re.search(r'(src|href)="(https?:)?//', html)
    assert "<script" not in html and '<link rel="stylesheet"' not in html


def test_git_commit_outside_a_checkout_is_unknown_not_an_error(tmp_path):
    assert git_commit(tmp_path) == "unknown (not a git checkout)"


def test_a_failure_midway_leaves_the_previous_report_intact(quick_report, tmp_path, monkeypatch):
    report, _ = quick_report
    out = tmp_path / "latest"
    write_report(report, out)
    before = _tree(out)
    calls = {"n": 0}
    real = report_module._write_table

    def failing(table, folder):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError("disk full (simulated)")
        real(table, folder)

    monkeypatch.setattr(report_module, "_write_table", failing)
    with pytest.raises(OSError, match="simulated"):
        write_report(report, out)
    assert calls["n"] == 3  # it did fail midway, after writing some tables
    assert _tree(out) == before
    assert _folders(tmp_path) == ["latest"]  # no temporary left


def test_an_interrupted_run_leaves_the_previous_report_intact(quick_report, tmp_path, monkeypatch):
    report, _ = quick_report
    out = tmp_path / "latest"
    write_report(report, out)
    before = _tree(out)

    def interrupted(report):
        raise KeyboardInterrupt

    monkeypatch.setattr(report_module, "render", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(report, out)
    assert _tree(out) == before
    assert _folders(tmp_path) == ["latest"]


def test_a_new_report_replaces_the_old_one_completely(quick_report, tmp_path):
    report, _ = quick_report
    out = tmp_path / "latest"
    write_report(report, out)
    (out / "data" / "stale.csv").write_text("from an older run\n")
    write_report(report, out)
    assert not (out / "data" / "stale.csv").exists()
    assert (out / MARKER).is_file()
    assert _folders(tmp_path) == ["latest"]


def test_a_folder_that_is_not_a_report_is_never_replaced(quick_report, tmp_path):
    report, _ = quick_report
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    with pytest.raises(CaseError, match="--out"):
        write_report(report, tmp_path / "mine")
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"
    (tmp_path / "afile").write_text("x")
    with pytest.raises(CaseError, match="a file"):
        write_report(report, tmp_path / "afile")
