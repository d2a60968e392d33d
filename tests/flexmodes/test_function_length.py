"""No function of the hub (flexmodes/) or the harness (validation/) grows past a length bound.

A long function hides its steps: the longest ones (a grid sweep of 153 lines, a report's
tables of 128, the identification of 162) were split into named steps, and this keeps them
so. Lines are counted from ``def`` to the function's last line without its docstring (an
Examples section is documentation, not code); a nested function counts inside its parent
too. The numerical kernels (analytic/, fem/) are not held to it here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("flexmodes", "validation")

#: Most lines of code a function may have. The longest after the split have 75
#: (flexmodes/cases.py manipulator: one reader a case-file field) and 74; the ones split
#: had 122 to 144.
MAX_CODE_LINES = 80


def code_lines(source: str) -> list[tuple[int, int, str]]:
    """(code lines, first line, name) of every function in ``source``, docstrings excluded."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            total = node.end_lineno - node.lineno + 1
            first = node.body[0]
            doc = 0
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                if isinstance(first.value.value, str):
                    doc = first.end_lineno - first.lineno + 1
            out.append((total - doc, node.lineno, node.name))
    return out


def test_the_count_leaves_out_the_docstring_and_sees_a_long_body():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_CODE_LINES))
    doc = '    """One line.\n\n    And more.\n    """\n'
    source = f"def long():\n{doc}{body}\n\n\ndef short():\n    pass\n"
    short_at = 1 + 4 + MAX_CODE_LINES + 3  # def, docstring, body, two blank lines
    assert code_lines(source) == [(MAX_CODE_LINES + 1, 1, "long"), (2, short_at, "short")]


@pytest.mark.parametrize("package", PACKAGES)
def test_no_function_is_longer_than_the_bound(package):
    long = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for lines, first, name in code_lines(path.read_text(encoding="utf-8")):
            if lines > MAX_CODE_LINES:
                long.append(f"{path.relative_to(ROOT)}:{first} {name}: {lines} lines")
    assert not long, (
        f"functions of more than {MAX_CODE_LINES} lines of code (split them into named "
        "steps):\n" + "\n".join(long)
    )
