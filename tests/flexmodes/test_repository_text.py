"""The repository's text cites only what a reader of the repository can open.

Messages, help, docstrings, case files, documents and report templates once pointed at a
folder outside the repository (the engineers' shared notes) and at issue numbers of a tracker
the user does not see. These tests scan every text file of the checkout: no such citation
anywhere, and every path into the repository named by the library, the cases, the documents,
the examples or the CI script exists.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Folders that are not the project's text: tools' caches, environments, built or generated output
#: (the reports are regenerated from the templates, which are scanned).
SKIPPED = {
    ".git",
    ".venv",
    ".ci-venv",
    "build",
    "reports",
    "_generated",
    "__pycache__",
    ".mypy_cache",
    ".import_linter_cache",
    ".hypothesis",
    ".ruff_cache",
    ".pytest_cache",
}
SUFFIXES = {".py", ".toml", ".md", ".j2", ".html", ".rst", ".txt", ".cfg", ".json", ".yml"}

# written in two parts so that this file does not cite what it forbids
OUTSIDE = re.compile(r"(?<![\w.-])" + "shared" + r"/")
ISSUE = re.compile(r"\bissues? ?#?\d+|(?<![\w&])#\d+\b", re.IGNORECASE)
#: In style sheets a '#' and 3 or 6 hex digits is a colour, not an issue.
COLOUR = re.compile(r"#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})\b")
PATH = re.compile(
    r"(?<![\w./-])((?:docs|cases|tests|benchmarks|examples|validation|analytic|fem|flexmodes|"
    r"\.ci)/[\w./-]*\w\.(?:md|py|toml|j2|html|csv|json|txt))\b"
)

#: Lines allowed to match, each with its reason: (file, text in the line).
ALLOWED = {
    # a test asserting that the reports' reasons cite neither: its pattern names both
    ("tests/validation/test_arm_report.py", 'r"issue|' + "shared" + '/"'),
}
#: Paths that name another project's file, not one of this repository.
FOREIGN = {"tests/test_convergence_h2.py"}  # scikit-fem's, cited in tests/fem/test_convergence.py


def _files() -> list[Path]:
    out = []
    for folder, subfolders, names in os.walk(ROOT):
        subfolders[:] = sorted(d for d in subfolders if d not in SKIPPED)  # not into a venv
        for name in sorted(names):
            path = Path(folder) / name
            if path.suffix in SUFFIXES or path.relative_to(ROOT).as_posix() == ".ci/run":
                out.append(path)
    return out


def _lines(path: Path):
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:  # a binary file with a text suffix
        return
    rel = path.relative_to(ROOT).as_posix()
    for number, line in enumerate(text.splitlines(), 1):
        if not any(rel == f and snippet in line for f, snippet in ALLOWED):
            yield rel, number, line


def test_the_scan_sees_the_projects_text():
    rels = {p.relative_to(ROOT).as_posix() for p in _files()}
    # the places where the stale citations were: help, case files, documents, templates
    assert {"flexmodes/cli.py", "docs/CASE_FORMAT.md", ".ci/run", "pyproject.toml"} <= rels
    assert any(r.startswith("cases/") and r.endswith(".toml") for r in rels)
    assert any(r.endswith(".j2") for r in rels)


def test_no_text_cites_a_folder_outside_the_repository():
    hits = [
        f"{rel}:{n}: {line.strip()}"
        for path in _files()
        for rel, n, line in _lines(path)
        if OUTSIDE.search(line)
    ]
    assert hits == [], "\n".join(hits)


def test_no_text_cites_an_issue_number():
    hits = []
    for path in _files():
        styled = path.suffix in {".html", ".j2"}
        for rel, n, line in _lines(path):
            text = COLOUR.sub("", line) if styled else line
            if ISSUE.search(text):
                hits.append(f"{rel}:{n}: {line.strip()}")
    assert hits == [], "\n".join(hits)


def test_every_path_the_project_names_exists():
    """Paths named by the library, cases, documents, examples and CI (the tests name
    placeholders such as docs/NAME.md, and files they create)."""
    hits = []
    for path in _files():
        if path.relative_to(ROOT).parts[0] == "tests":
            continue
        for rel, n, line in _lines(path):
            for m in PATH.finditer(line):
                target = m.group(1)
                if target not in FOREIGN and not (ROOT / target).exists():
                    hits.append(f"{rel}:{n}: {target}")
    assert hits == [], "\n".join(hits)


def test_the_patterns_catch_what_they_are_for():
    # the patterns, on the stale texts that were in the repository
    assert OUTSIDE.search("see " + "shared" + "/CASE_FORMAT.md")
    assert ISSUE.search("The aim of issue " + "2: 10 modes in under 20 ms")
    assert ISSUE.search("fixed in #" + "12")
    assert not ISSUE.search("color: #17becf") and not ISSUE.search("a tuple of 2 issues")
    assert COLOUR.sub("", "color: #" + "116329;") == "color: ;"
    assert PATH.search("(benchmarks/distributed.py)").group(1) == "benchmarks/distributed.py"
