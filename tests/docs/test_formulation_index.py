"""docs/FORMULATION.md is the index of the code: every numbered equation is cited by the code.

An equation is numbered in a ``text`` code block of docs/FORMULATION.md by its label at the end
of a line, ``(D.3)``: a section letter and a number. A kernel implementing it cites it in its
docstring or a comment in one fixed form, ``docs/FORMULATION.md (D.3)``, or several at once,
``docs/FORMULATION.md (D.3, D.4)``, on one line. These tests fail when

- an equation is cited nowhere in the library (analytic/, fem/, flexmodes/, validation/);
- any file of the repository cites a label the document does not define;
- a citation is written in another form (``FORMULATION.md (D.3)``, ``docs/FORMULATION.md, (D.3)``,
  wrapped over two lines), which a reader could not search for;
- the document defines a label twice, skips a number, or refers in its prose to a label it
  does not define.

The checks are plain functions of text, exercised on small documents first, so that each can
be seen to fail.
"""

from __future__ import annotations

import os
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENT = ROOT / "docs" / "FORMULATION.md"
#: This file writes wrong citations on purpose (the checks' own tests).
THIS = Path(__file__).resolve()

#: Where the equations must be cited: the library's packages.
LIBRARY = ("analytic", "fem", "flexmodes", "validation")
#: Where a citation, if there is one, must name an equation that exists.
CITING = (*LIBRARY, "tests", "benchmarks", "examples", "docs", "cases")
SKIPPED = {"__pycache__", "_generated", ".hypothesis"}
SUFFIXES = {".py", ".md", ".toml", ".j2", ".rst", ".txt"}

LABEL = r"[A-Z]\.\d+"
#: A definition: a label in parentheses ending a line of a ``text`` block.
DEFINITION = re.compile(rf"\s\(({LABEL})\)\s*$")
#: A citation in the fixed form, one or several labels.
CITATION = re.compile(rf"docs/FORMULATION\.md \(({LABEL}(?:, {LABEL})*)\)")
#: Anything that looks like a citation of a label: the fixed form or a variant of it.
LOOSE = re.compile(rf"(?:docs/)?FORMULATION\.md[\s#,:;'\"`*]*\(\s*{LABEL}")
#: A label referred to in the document's prose, alone or as the ends of a range.
REFERENCE = re.compile(rf"\(({LABEL})\)")


def _lines(text: str):
    """(line number, line, whether it is inside a ``text`` block) of a Markdown document."""
    inside = False
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if stripped.startswith("```"):
            inside = not inside and stripped == "```text"
            continue
        yield number, line, inside


def definitions(text: str) -> dict[str, list[int]]:
    """Label -> the line numbers defining it, from the ``text`` blocks of a document."""
    out: dict[str, list[int]] = defaultdict(list)
    for number, line, inside in _lines(text):
        match = DEFINITION.search(line) if inside else None
        if match:
            out[match.group(1)].append(number)
    return dict(out)


def citations(text: str) -> list[tuple[str, int]]:
    """(label, line number) of every citation in the fixed form."""
    out = []
    for number, line in enumerate(text.splitlines(), 1):
        for match in CITATION.finditer(line):
            out += [(label, number) for label in match.group(1).split(", ")]
    return out


def malformed(text: str) -> list[tuple[int, str]]:
    """(line number, text) of citations of a label not written in the fixed form."""
    strict = {m.start() for m in CITATION.finditer(text)}
    out = []
    for match in LOOSE.finditer(text):
        if match.start() not in strict:
            number = text.count("\n", 0, match.start()) + 1
            out.append((number, match.group(0)))
    return out


def gaps(labels: set[str]) -> list[str]:
    """Labels missing from the runs 1, 2, ... of each section letter."""
    by_letter: dict[str, set[int]] = defaultdict(set)
    for label in labels:
        letter, number = label.split(".")
        by_letter[letter].add(int(number))
    return [
        f"{letter}.{k}"
        for letter, numbers in sorted(by_letter.items())
        for k in range(1, max(numbers) + 1)
        if k not in numbers
    ]


def prose_references(text: str) -> set[str]:
    """Labels referred to outside the definitions (prose, tables, other lines of blocks)."""
    found = set()
    for _, line, inside in _lines(text):
        body = DEFINITION.sub("", line) if inside else line
        found |= set(REFERENCE.findall(body))
    return found


def _files(folders: tuple[str, ...]) -> list[Path]:
    out = []
    for top in folders:
        for folder, subfolders, names in os.walk(ROOT / top):
            subfolders[:] = sorted(d for d in subfolders if d not in SKIPPED)
            out += [Path(folder) / n for n in sorted(names) if Path(n).suffix in SUFFIXES]
    return out


def _cited(folders: tuple[str, ...]) -> dict[str, list[str]]:
    """Label -> 'path:line' of each citation in the files of ``folders``."""
    out: dict[str, list[str]] = defaultdict(list)
    for path in _files(folders):
        if path in (DOCUMENT, THIS):
            continue
        rel = path.relative_to(ROOT).as_posix()
        for label, number in citations(path.read_text(encoding="utf-8")):
            out[label].append(f"{rel}:{number}")
    return dict(out)


# --------------------------------------------------------------------------------------------
# The checks on small documents: each can fail
# --------------------------------------------------------------------------------------------

SAMPLE = """\
# Title

Prose that refers to (A.1) and to (A.2)-(B.1), and to a missing (Z.9).

```text
x = y + 1                          (A.1)
y = 2 x, not a definition (A.2) in the middle of a line
z = 3                              (A.2)
```

    indented block, not a text fence  (A.7)

```python
a = 1  # (B.2) in another language's block is no definition
```

```text
w = 4   (B.1)
w = 5   (B.1)
v = 6   (B.3)
```
"""


def test_definitions_are_the_labels_ending_lines_of_text_blocks():
    assert definitions(SAMPLE) == {"A.1": [6], "A.2": [8], "B.1": [18, 19], "B.3": [20]}


def test_a_label_defined_twice_and_a_skipped_number_are_seen():
    defined = definitions(SAMPLE)
    assert [label for label, lines in defined.items() if len(lines) > 1] == ["B.1"]
    assert gaps(set(defined)) == ["B.2"]


def test_a_prose_reference_to_an_undefined_label_is_seen():
    assert prose_references(SAMPLE) - set(definitions(SAMPLE)) == {"Z.9", "A.7", "B.2"}


def test_citations_in_the_fixed_form_are_found_one_or_several_a_line():
    code = (
        '"""Solves docs/FORMULATION.md (D.2), see also docs/FORMULATION.md (W.1, W.6)."""\n'
        "x = 1  # docs/FORMULATION.md (E.4)\n"
    )
    assert citations(code) == [("D.2", 1), ("W.1", 1), ("W.6", 1), ("E.4", 2)]
    assert malformed(code) == []


@pytest.mark.parametrize(
    "code",
    [
        "# FORMULATION.md (D.3)",  # without the folder
        "# docs/FORMULATION.md, (D.3)",
        "# docs/FORMULATION.md(D.3)",
        "# docs/FORMULATION.md (D.3 and D.4)",  # the first label is read, the rest is not
        "# see docs/FORMULATION.md\n# (D.3)",  # wrapped
        "``docs/FORMULATION.md`` (D.3)",
    ],
)
def test_a_citation_in_another_form_is_malformed(code):
    assert malformed(code), code


def test_an_uncited_equation_and_a_citation_of_nothing_are_seen():
    defined = set(definitions(SAMPLE))
    code = "# docs/FORMULATION.md (A.1, Q.9)"
    cited = {label for label, _ in citations(code)}
    assert defined - cited == {"A.2", "B.1", "B.3"}
    assert cited - defined == {"Q.9"}


# --------------------------------------------------------------------------------------------
# The repository
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def document() -> str:
    return DOCUMENT.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def defined(document) -> dict[str, list[int]]:
    return definitions(document)


def test_the_document_numbers_its_equations_once_each_without_gaps(defined):
    assert len(defined) >= 40, "the document should number its equations"
    twice = {label: lines for label, lines in defined.items() if len(lines) > 1}
    assert not twice, f"labels defined more than once (label: lines): {twice}"
    assert not gaps(set(defined)), f"numbers skipped: {gaps(set(defined))}"


def test_the_document_refers_only_to_its_own_labels(document, defined):
    unknown = prose_references(document) - set(defined)
    assert not unknown, f"docs/FORMULATION.md refers to undefined labels: {sorted(unknown)}"


def test_every_equation_is_cited_by_the_library(defined):
    cited = _cited(LIBRARY)
    missing = sorted(set(defined) - set(cited), key=lambda s: (s[0], int(s[2:])))
    assert not missing, (
        f"equations of docs/FORMULATION.md cited nowhere in {', '.join(LIBRARY)}: {missing} "
        "(cite each in the kernel that implements it: 'docs/FORMULATION.md (X.n)')"
    )


def test_every_citation_names_an_equation_of_the_document(defined):
    cited = _cited(CITING)
    unknown = {label: where for label, where in cited.items() if label not in defined}
    assert not unknown, f"citations of labels docs/FORMULATION.md does not define: {unknown}"


def test_every_citation_is_in_the_fixed_form():
    bad = []
    for path in _files(CITING):
        if path in (DOCUMENT, THIS):
            continue
        rel = path.relative_to(ROOT).as_posix()
        bad += [f"{rel}:{n}: {t!r}" for n, t in malformed(path.read_text(encoding="utf-8"))]
    assert not bad, "citations not in the form 'docs/FORMULATION.md (X.n)':\n" + "\n".join(bad)
