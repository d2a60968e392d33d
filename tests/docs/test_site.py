"""The documentation site covers the repository's documents and public API.

The site itself is built by CI with warnings as errors (``.ci/run``); these checks are the
ones a build cannot make: that nothing is left out of it.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
SITE = DOCS / "site"

#: public entry points outside the packages' ``__all__`` that the tutorials build on; each
#: has an ``Examples`` section run as a doctest (``pytest --doctest-modules`` in .ci/run)
ENTRY_POINTS = (
    "flexmodes.solvers:solve",
    "flexmodes.modal:modal_data",
    "flexmodes.modal:exact_frequency_response",
    "flexmodes.modal:modal_model",
    "flexmodes.statespace:state_space",
    "flexmodes.identify:identify",
    "validation.compare:pair_modes",
    "flexmodes.formulas:mac_vectors",
)


def _load_extension():
    spec = importlib.util.spec_from_file_location(
        "plain_docstrings", SITE / "_ext" / "plain_docstrings.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("plain_docstrings", module)
    spec.loader.exec_module(module)
    return module


def test_every_document_is_a_page() -> None:
    # each docs/NAME.md is included (not copied) by the page docs/site/NAME.md
    for document in sorted(DOCS.glob("*.md")):
        page = SITE / document.name
        assert page.exists(), f"{document.relative_to(ROOT)} is not on the site: add {page}"
        text = page.read_text(encoding="utf-8")
        assert f"{{include}} ../{document.name}" in text, f"{page} does not include {document}"
        index = (SITE / "index.md").read_text(encoding="utf-8")
        assert re.search(rf"^{document.stem}$", index, re.M), f"{page.name} not in the toctree"


def test_every_package_is_in_the_api_reference() -> None:
    packages = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "setuptools"
    ]["packages"]
    top = sorted({p.split(".")[0] for p in packages})
    api = (SITE / "api.rst").read_text(encoding="utf-8")
    listed = re.findall(r"^   (\w+)$", api, re.M)
    assert listed and sorted(listed) == top


def _public_functions() -> list[str]:
    names = list(ENTRY_POINTS)
    for package in ("flexmodes", "analytic", "fem"):
        module = importlib.import_module(package)
        for name in module.__all__:
            if inspect.isfunction(getattr(module, name)):
                names.append(f"{package}:{name}")
    return names


@pytest.mark.parametrize("name", _public_functions())
def test_public_function_has_an_example(name: str) -> None:
    module, attribute = name.split(":")
    doc = inspect.getdoc(getattr(importlib.import_module(module), attribute)) or ""
    assert re.search(r"^Examples\n-{8}\n(?:.*\n)*?>>> ", doc + "\n", re.M), (
        f"{name} has no Examples section with a doctest"
    )


@pytest.mark.parametrize(
    ("line", "escaped"),
    [
        ("error |f - f_exact| / f_exact", r"error \|f - f_exact\| / f_exact"),
        ("growth exponent sqrt(|mu_+|) L", r"growth exponent sqrt(\|mu\_+\|) L"),
        ("shape (*grid, modes)", r"shape (\*grid, modes)"),
        ("cases/*.toml; all", r"cases/\*.toml; all"),
        ("the *deformation coordinates* of", "the *deformation coordinates* of"),
        ("``|x|`` and :func:`a_b` and `c_`", "``|x|`` and :func:`a_b` and `c_`"),
        ("by ``factor``^3", r"by ``factor``\ ^3"),
        ("**strong** text", "**strong** text"),
    ],
)
def test_plain_docstring_characters_are_escaped(line: str, escaped: str) -> None:
    assert _load_extension().escape_line(line) == escaped


def test_literal_and_doctest_blocks_are_left_alone() -> None:
    lines = [
        "Ten DOFs, in this order::",
        "",
        "    0 u_a   |x|",
        "",
        "Back to |text|.",
        ">>> abs(-1)  # |x|",
        "1",
        "",
        "after *",
    ]
    assert _load_extension().escape_docstring(lines) == [
        "Ten DOFs, in this order::",
        "",
        "    0 u_a   |x|",
        "",
        r"Back to \|text\|.",
        ">>> abs(-1)  # |x|",
        "1",
        "",
        r"after \*",
    ]
