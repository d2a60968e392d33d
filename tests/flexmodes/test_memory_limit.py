"""A request over the memory budget is refused before allocation, end to end: a real
``flexmodes solve`` under an address-space limit (``RLIMIT_AS``, as ``ulimit -v`` sets it)
exits with status 2 and the budget's one line, where it grew to a MemoryError before (11.8 GB
for ``--modes 1000000000`` with the exact solver, 7.9 GB with exudyn and for ``--elements
1000000000`` with fem).

The default budget is half the room left below the limit (flexmodes.budget), so the limit
makes the refusal come from the budget and not from the machine's memory. A tests whose
request only a solver's own ``memory_estimate`` can judge (the mesh) is skipped while that
solver's package has none.
"""

from __future__ import annotations

import re
import resource
import subprocess
import sys
from pathlib import Path

import pytest

import analytic
import fem
from fem import exudyn_model

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "cases" / "three_link_industrial.toml"

#: The address-space limit of the child, bytes: a normal solve of the bundled three-link arm
#: peaks at 0.31 (analytic), 0.35 (fem) and 0.39 GB (exudyn) of virtual size (VmPeak,
#: measured), so 1.5 GB leaves room for it and none for a runaway request.
LIMIT = 1_500_000_000

ESTIMATORS = {"analytic": analytic, "fem": fem, "exudyn": exudyn_model}


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))


def solve_limited(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flexmodes", "solve", str(THREE), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        preexec_fn=_limited,
    )


def _needs_estimator(solver: str):
    return pytest.mark.skipif(
        not hasattr(ESTIMATORS[solver], "memory_estimate"),
        reason=f"the {solver} solver's package has no memory_estimate yet",
    )


REFUSAL = re.compile(
    r"flexmodes: error: --(?P<option>[a-z]+) 1000000000 needs about \S+ [kMGT]?B of memory; "
    r"the budget is \S+ [kMGT]?B \(--memory-budget\)"
)


def _assert_refused(out: subprocess.CompletedProcess, option: str) -> None:
    assert out.returncode == 2, out.stderr[-3000:]
    assert out.stdout == ""
    lines = out.stderr.splitlines()
    assert len(lines) == 1, out.stderr[-3000:]
    match = REFUSAL.fullmatch(lines[0])
    assert match and match["option"] == option, lines[0]
    # the budget is half the room under the limit: well under the limit itself
    assert "MemoryError" not in out.stderr


@pytest.mark.parametrize("solver", ["analytic", "fem", "exudyn"])
def test_a_billion_modes_are_refused_under_an_address_space_limit(solver: str) -> None:
    """The result's mode shapes alone (the hub's own estimate) need terabytes: refused by
    every solver, with or without its own estimator."""
    _assert_refused(solve_limited("--solver", solver, "--modes", "1000000000"), "modes")


@pytest.mark.parametrize(
    "solver", [pytest.param(s, marks=_needs_estimator(s)) for s in ("fem", "exudyn")]
)
def test_a_billion_elements_are_refused_under_an_address_space_limit(solver: str) -> None:
    _assert_refused(solve_limited("--solver", solver, "--elements", "1000000000"), "elements")


@pytest.mark.parametrize("solver", ["analytic", "fem", "exudyn"])
def test_an_ordinary_request_still_runs_under_the_same_limit(solver: str) -> None:
    """The limit and the default budget leave an ordinary solve alone (so the refusals above
    are the budget's, not a limit too tight for anything)."""
    out = solve_limited("--solver", solver, "--modes", "10")
    assert out.returncode == 0, out.stderr[-3000:]
    assert len(out.stdout.splitlines()) == 13
