"""The memory budget (flexmodes.budget and the check in flexmodes.solvers.solve): a request
over the budget is refused before the solver runs, naming the option that drives it.

The solver packages' estimators are monkeypatched here (each is checked in its own package's
tests); what is tested is the budget: its default, its override, the refusal and the option
named. The end-to-end refusal under an address-space limit is tests/flexmodes/test_memory_limit.py.
"""

from __future__ import annotations

import math
import pickle
import resource
import tracemalloc
from pathlib import Path

import pytest

import analytic
import fem
from flexmodes import budget as B
from flexmodes.cases import load_case
from flexmodes.errors import BudgetError, OptionError, format_bytes
from flexmodes.solvers import solve

THREE = load_case(Path(__file__).resolve().parents[2] / "cases" / "three_link_industrial.toml")
GB = 10**9


@pytest.fixture
def no_solving(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any solver that runs fails the test: the refusal comes first."""

    def must_not_run(*args, **kwargs):
        raise AssertionError("the solver ran although the request is over the budget")

    monkeypatch.setattr(analytic, "solve", must_not_run)
    monkeypatch.setattr(fem, "solve", must_not_run)


def _estimator(monkeypatch: pytest.MonkeyPatch, package, fn) -> None:
    monkeypatch.setattr(package, "memory_estimate", fn, raising=False)


def test_modes_over_the_budget_are_refused_naming_modes(monkeypatch, no_solving) -> None:
    # a made-up solver that needs 120 bytes a mode
    _estimator(monkeypatch, analytic, lambda arm, *, theory, modes, **kw: 120 * modes)
    with pytest.raises(BudgetError) as info:
        solve(THREE, modes=10**9, memory_budget=12 * GB)
    err = info.value
    assert err.options == (("modes", 10**9),) and err.budget == 12 * GB
    assert err.needed == 120 * 10**9 + B.result_memory(THREE, modes=10**9)
    assert err.command_line_text() == (
        f"--modes 1000000000 needs about {format_bytes(err.needed)} of memory; "
        "the budget is 12 GB (--memory-budget)"
    )
    assert str(err).startswith("modes=1000000000 needs about ")
    assert isinstance(err, OptionError) and isinstance(err, ValueError)
    assert str(pickle.loads(pickle.dumps(err))) == str(err)


def _fem_estimate(arm, *, theory, modes, elements=None):
    # a made-up mesh of 'elements' per link (default 100), 1 kB an element, 1 kB a mode
    return 1000 * (100 if elements is None else elements) * arm.n_links + 1000 * modes


def test_elements_over_the_budget_are_refused_naming_elements(monkeypatch, no_solving) -> None:
    _estimator(monkeypatch, fem, _fem_estimate)
    with pytest.raises(BudgetError) as info:
        solve(THREE, solver="fem", modes=10, elements=10**7, memory_budget=GB)
    assert info.value.options == (("elements", 10**7),)
    assert info.value.command_line_text().startswith("--elements 10000000 needs about 30 GB")


def test_two_options_that_only_together_drive_the_estimate_are_named_together(
    monkeypatch, no_solving
) -> None:
    _estimator(monkeypatch, fem, _fem_estimate)
    # the mesh alone needs 1.5 GB, the modes alone (with their shapes) 2 GB: neither option
    # returned to its default brings the request within 1 GB, both together do
    with pytest.raises(BudgetError) as info:
        solve(THREE, solver="fem", modes=400_000, elements=500_000, memory_budget=GB)
    assert info.value.options == (("elements", 500_000), ("modes", 400_000))
    assert info.value.command_line_text().startswith(
        "--elements 500000 with --modes 400000 needs about 3.5 GB"
    )


def test_the_method_is_named_when_it_drives_the_estimate(monkeypatch, no_solving) -> None:
    def estimate(arm, *, theory, modes, method="dynamic-stiffness"):
        return 100 * GB if method == "paper" else 1000

    _estimator(monkeypatch, analytic, estimate)
    with pytest.raises(BudgetError) as info:
        solve(THREE, modes=10, method="paper", memory_budget=GB)
    assert info.value.options == (("method", "paper"),)
    assert info.value.command_line_text().startswith("--method paper needs about 100 GB")


def test_a_model_too_large_at_the_smallest_request_is_named(monkeypatch, no_solving) -> None:
    _estimator(monkeypatch, fem, lambda arm, *, theory, modes, elements=None: 50 * GB)
    with pytest.raises(BudgetError) as info:
        solve(THREE, solver="fem", modes=10, memory_budget=GB)
    assert info.value.options == ()
    assert info.value.command_line_text().startswith(
        "the 3-link case with solver fem at 1 mode and the default mesh needs about 50 GB"
    )


def test_an_infinite_budget_refuses_nothing(monkeypatch) -> None:
    _estimator(monkeypatch, analytic, lambda arm, *, theory, modes, **kw: 10**30)
    assert solve(THREE, modes=2, memory_budget=math.inf).n_modes == 2


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, "1GB", True])
def test_a_bad_budget_is_an_option_error(bad) -> None:
    with pytest.raises(OptionError) as info:
        solve(THREE, modes=1, memory_budget=bad)
    assert info.value.option == "memory_budget"
    assert info.value.command_line_text().startswith("<command line>: --memory-budget: found ")


def test_without_an_estimator_only_the_hubs_own_allocation_is_bounded(monkeypatch) -> None:
    monkeypatch.delattr(analytic, "memory_estimate", raising=False)
    assert B.estimate_memory(THREE, solver="analytic", theory="timoshenko", modes=7) == (
        B.result_memory(THREE, modes=7)
    )


def test_the_hub_allocates_nothing_before_it_refuses(no_solving) -> None:
    """--modes 1e12: the hub's own estimate (the mode shapes, 4 TB) refuses it at the default
    budget, having allocated less than a megabyte (tracemalloc counts every Python and numpy
    allocation)."""
    tracemalloc.start()
    try:
        with pytest.raises(BudgetError) as info:
            solve(THREE, modes=10**12)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert info.value.options == (("modes", 10**12),)
    assert peak < 10**6


def test_result_memory_is_the_shape_array_times_its_copies() -> None:
    # 3 links x 21 stations, 2 components, float64
    assert B.result_memory(THREE, modes=10) == B.RESULT_COPIES * 10 * 63 * 2 * 8


def test_the_default_budget_is_half_the_smaller_of_memory_and_address_space(monkeypatch) -> None:
    monkeypatch.setattr(B, "available_memory", lambda: 20 * GB)
    monkeypatch.setattr(B, "address_space_room", lambda: None)
    assert B.default_budget() == 10 * GB
    monkeypatch.setattr(B, "address_space_room", lambda: 3 * GB)
    assert B.default_budget() == int(1.5 * GB)
    monkeypatch.setattr(B, "available_memory", lambda: None)
    monkeypatch.setattr(B, "address_space_room", lambda: None)
    assert B.default_budget() == B.FALLBACK_BUDGET


def test_available_memory_is_read_from_the_machine() -> None:
    avail = B.available_memory()
    assert avail is not None and 0 < avail <= B._meminfo_bytes("MemTotal")


def test_address_space_room_is_the_limit_less_the_present_size(monkeypatch) -> None:
    size = B._meminfo_bytes("VmSize", Path("/proc/self/status"))
    assert size is not None and size > 0
    limit = size + 5 * GB
    monkeypatch.setattr(resource, "getrlimit", lambda which: (limit, resource.RLIM_INFINITY))
    room = B.address_space_room()
    # the process's size moves by a few pages between the two reads
    assert abs(room - 5 * GB) < 10**8
    monkeypatch.setattr(
        resource, "getrlimit", lambda which: (resource.RLIM_INFINITY, resource.RLIM_INFINITY)
    )
    assert B.address_space_room() is None
