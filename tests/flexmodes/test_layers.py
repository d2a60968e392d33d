"""The layers of the code, as the import-linter contract in pyproject.toml states them.

flexmodes core <- analytic, fem (independent) <- the hub's solver dispatch <- validation <- the
command line and the benchmarks. The contract is checked on the repository, shown to break on
a deliberate violation (in a copy of the packages), and shown to cover every hub module, so
that a new module cannot slip past the layers by being named nowhere.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("flexmodes", "analytic", "fem", "validation", "benchmarks")

#: import-linter's own command, run on a folder, without its cache (the run takes well under a
#: second, and a cache would be one more file in the checkout)
LINT = (
    "import sys; from importlinter.cli import lint_imports; "
    "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))"
)


def _lint(folder: Path) -> subprocess.CompletedProcess[str]:
    # the folder first on the path, so that its copies of the packages are the ones analysed
    env = {**os.environ, "PYTHONPATH": str(folder)}
    return subprocess.run(
        [sys.executable, "-c", LINT],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _contract() -> dict:
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (contract,) = [c for c in doc["tool"]["importlinter"]["contracts"] if c["id"] == "layers"]
    return contract


def _named_modules(contract: dict) -> set[str]:
    names: set[str] = set()
    for layer in contract["layers"]:
        for part in layer.replace("|", ":").split(":"):
            names.add(part.strip().strip("()"))
    return names


def test_the_repository_keeps_its_layers():
    run = _lint(ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    # the layers of the code, those inside analytic/ and inside analytic/member/
    assert "3 kept, 0 broken" in run.stdout, run.stdout


def test_every_hub_module_and_package_is_in_a_layer():
    named = _named_modules(_contract())
    hub = {f"flexmodes.{p.stem}" for p in (ROOT / "flexmodes").glob("*.py")} - {
        "flexmodes.__init__"
    }
    assert hub - named == set(), "hub modules in no layer of pyproject.toml"
    assert {"analytic", "fem", "validation", "benchmarks"} <= named


def test_the_declared_exceptions_are_only_the_lazy_modal_dispatch():
    """The one known cycle (flexmodes.modal's dispatch functions import the solver's module
    inside the call); any other exception must be argued in pyproject.toml and here."""
    ignored = _contract()["ignored_imports"]
    assert {i.split(" -> ")[0] for i in ignored} == {"flexmodes.modal"}, ignored


@pytest.mark.parametrize(
    ("module", "line", "message"),
    [
        # a lazy import inside a function counts like one at the top of the module
        (
            "flexmodes/model.py",
            "\ndef _deliberate():\n    import validation.report\n",
            "flexmodes.model is not allowed to import validation",
        ),
        ("analytic/shapes.py", "\nimport fem.assembly\n", "analytic is not allowed to import fem"),
        (
            "validation/tables.py",
            "\nimport flexmodes.cli\n",
            "validation is not allowed to import flexmodes.cli",
        ),
        # the two exact methods check each other, so neither may use the other
        (
            "analytic/paper/matrix.py",
            "\nimport analytic.dynamic_stiffness.roots\n",
            "analytic.paper is not allowed to import analytic.dynamic_stiffness",
        ),
        (
            "analytic/member/constants.py",
            "\nimport analytic.member.basis\n",
            "analytic.member.constants is not allowed to import analytic.member.basis",
        ),
    ],
    ids=[
        "core-imports-validation",
        "analytic-imports-fem",
        "validation-imports-cli",
        "paper-imports-dynamic-stiffness",
        "member-constants-import-basis",
    ],
)
def test_a_deliberate_violation_breaks_the_contract(tmp_path, module, line, message):
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / module, "a", encoding="utf-8") as f:
        f.write(line)
    run = _lint(tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert message in run.stdout, run.stdout
