"""The time budget: each solver's run-time estimate, and requests over the budget refused
before they start (exit status 2, one line naming --time-budget).

Nothing here is timed: the estimates are compared with each other (they grow with the modes,
the links and the mesh) and with the budget; their calibration against measured times is in
reports/memory/memory.md (python -m benchmarks.memory).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from arm_strategies import ten_link_chain

import analytic
import fem
from fem import exudyn_model
from flexmodes import load_case
from flexmodes.budget import DEFAULT_TIME_BUDGET, estimate_time
from flexmodes.cli import main
from flexmodes.errors import OptionError, TimeBudgetError
from flexmodes.model import Manipulator
from flexmodes.solvers import solve

CASES = Path(__file__).resolve().parents[2] / "cases"
TWO = CASES / "two_link_paper.toml"
SOLVERS = ("analytic", "fem", "exudyn")


def _chain(n: int) -> Manipulator:
    base = load_case(CASES / "three_link_industrial.toml")
    return Manipulator(
        name=f"{n}-link chain",
        links=(base.links[1],) * n,
        joints=(base.joints[0], *(base.joints[1],) * (n - 1)),
    )


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_request_over_a_tiny_budget_is_refused_before_it_runs(solver: str) -> None:
    arm = load_case(TWO)
    with pytest.raises(TimeBudgetError) as info:
        solve(arm, solver=solver, modes=3, time_budget=1e-6)
    assert isinstance(info.value, OptionError)  # exit status 2
    assert "time_budget=" in str(info.value) and f"solver {solver}" in str(info.value)
    assert info.value.needed > 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
def test_the_command_line_refusal_is_one_line_with_status_2(solver: str, capsys) -> None:
    status = main(["solve", str(TWO), "--solver", solver, "--time-budget", "1e-6"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith("flexmodes: error: --modes 10 with solver " + solver)
    assert "(--time-budget; inf: no limit)" in err[0]


def test_the_default_budget_refuses_a_runaway_request_only() -> None:
    """The paper method's dense determinants grow with the cube of the links: 100 modes of a
    200-link chain are estimated at hours (10 modes took over 12 minutes, measured)."""
    chain = _chain(200)
    with pytest.raises(TimeBudgetError) as info:
        solve(chain, method="paper", modes=100)
    assert info.value.budget == DEFAULT_TIME_BUDGET and info.value.needed > 3600
    # the bundled arms at their usual requests are far inside it
    for solver in SOLVERS:
        need = estimate_time(load_case(TWO), solver=solver, theory="timoshenko", modes=10)
        assert 0 < need < DEFAULT_TIME_BUDGET / 100, (solver, need)


@pytest.mark.parametrize("budget", [0, -1.0, math.nan, True, "1"])
def test_bad_time_budgets_are_refused(budget) -> None:
    with pytest.raises(OptionError, match="time_budget"):
        solve(load_case(TWO), time_budget=budget)


def test_inf_is_no_limit() -> None:
    assert solve(load_case(TWO), modes=2, time_budget=math.inf).n_modes == 2


@pytest.mark.parametrize(
    "estimate", [analytic.time_estimate, fem.time_estimate, exudyn_model.time_estimate]
)
def test_the_estimates_grow_with_modes_links_and_mesh(estimate) -> None:
    arm = ten_link_chain()
    by_modes = [estimate(arm, theory="timoshenko", modes=m) for m in (10, 100, 1000)]
    assert by_modes == sorted(by_modes) and by_modes[0] < by_modes[-1]
    by_links = [estimate(_chain(n), theory="timoshenko", modes=10) for n in (2, 20, 200)]
    assert by_links == sorted(by_links) and by_links[0] < by_links[-1]
    if estimate is not analytic.time_estimate:
        coarse = estimate(arm, theory="timoshenko", modes=10, elements=10)
        fine = estimate(arm, theory="timoshenko", modes=10, elements=10_000)
        assert fine > 100 * coarse


def test_the_paper_method_is_estimated_slower_on_long_chains() -> None:
    chain = _chain(200)
    paper = analytic.time_estimate(chain, theory="timoshenko", modes=10, method="paper")
    ds = analytic.time_estimate(chain, theory="timoshenko", modes=10)
    assert paper > 100 * ds
