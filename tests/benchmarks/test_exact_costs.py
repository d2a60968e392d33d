"""The exact solver's time split into its parts (benchmarks/exact_costs.py): plumbing and
arithmetic, not speed.

Checked: the wrapped parts add up to the total and none is negative; the wrappers see the
solver's evaluations (at least the batches and trial frequencies the solve itself reports)
and leave it as it was, both while they are in place (the same frequencies bit for bit) and
after (the original functions back); a posture map has no mode vectors or shapes; the summary
speaks of the slowest three-link case.
"""

from __future__ import annotations

import numpy as np
import pytest

import analytic
import analytic.dynamic_stiffness as ds
from analytic.dynamic_stiffness import roots
from benchmarks import exact_costs
from benchmarks.workloads import three_link

#: The parts are differences of perf_counter readings of one run: they add up to its total
#: up to the rounding of those differences (seconds of order 1e-2, eps 2.2e-16).
SUM_ATOL = 1e-12


def _solve():
    return analytic.solve(three_link((45.0, 90.0)), theory="euler-bernoulli", modes=4)


def test_the_parts_of_a_solve_add_up_and_see_its_evaluations():
    own = _solve()
    got = exact_costs.breakdown(_solve, repeats=2)
    parts = got["parts"]
    assert sum(parts[name] for name in exact_costs.PARTS) == pytest.approx(
        parts["total"], abs=SUM_ATOL
    )
    assert all(parts[name] > 0.0 for name in exact_costs.PARTS)
    # every batch the solve counts is seen, and the factorisation-error samples besides
    assert got["batches"] > own.details["count_batches"]
    assert got["frequencies"] > own.details["count_evaluations"]
    assert len(got["totals_s"]) == 2
    # the smallest batches of both runs: a few frequencies each, timed
    assert got["batch_cost"]["batches"] >= 2 and got["batch_cost"]["median_s"] > 0.0
    assert parts["total"] in got["totals_s"]


def test_the_wrappers_change_no_result_and_are_removed_afterwards():
    originals = (roots.Counter._one, roots._f_values, ds.find_roots, ds.natural_modes)
    plain = _solve().frequencies_hz
    with exact_costs.instrumented() as clock:
        assert roots.Counter._one is not originals[0]
        wrapped = _solve().frequencies_hz
        assert clock.batches > 0
    np.testing.assert_array_equal(wrapped, plain)
    assert (roots.Counter._one, roots._f_values, ds.find_roots, ds.natural_modes) == originals


def test_a_posture_map_has_no_mode_vectors_and_no_shapes():
    angles = np.array([[0.0, 0.0], [30.0, -60.0]])
    arm = three_link()
    got = exact_costs.breakdown(
        lambda: analytic.sweep(arm, angles, theory="euler-bernoulli", modes=3), repeats=1
    )
    parts = got["parts"]
    assert parts["shapes_and_result"] == 0.0
    assert parts["evaluations"] > 0.0 and parts["root_search"] > 0.0
    assert sum(parts[name] for name in exact_costs.PARTS) == pytest.approx(
        parts["total"], abs=SUM_ATOL
    )


def test_split_subtracts_each_part_from_the_one_around_it():
    clock = exact_costs._Clock()
    clock.seconds.update(evaluations=3.0, find_roots=5.0, natural_modes=6.0)
    assert exact_costs.split(clock, 10.0) == {
        "evaluations": 3.0,
        "root_search": 2.0,
        "plan_and_vectors": 1.0,
        "shapes_and_result": 4.0,
        "total": 10.0,
    }
    clock.seconds["natural_modes"] = 0.0  # a sweep: no natural_modes around find_roots
    assert exact_costs.split(clock, 10.0)["plan_and_vectors"] == 5.0


def _case(label, workload, total, evaluations, count=1):
    rest = total - evaluations
    parts = {
        "evaluations": evaluations,
        "root_search": rest,
        "plan_and_vectors": 0.0,
        "shapes_and_result": 0.0,
        "total": total,
    }
    return {
        "label": label,
        "workload": workload,
        "modes": 10,
        "count": count,
        "parts": parts,
        "batches": 1,
        "frequencies": 1,
        "totals_s": [total],
    }


def test_the_summary_speaks_of_the_slowest_three_link_case_and_the_map_per_posture():
    res = {
        "cases": [
            _case("three-link arm a", "three_link", 0.030, 0.020),
            _case("three-link arm b", "three_link", 0.040, 0.010),
            _case("posture map, 8 postures", "map", 0.016, 0.012, count=8),
        ]
    }
    targets = {"exact_ms": 1.0, "chain_200_modes_ms": 100.0, "parallel_postures_per_s": 1e4}
    rows = exact_costs.summary_rows(res, targets=targets)
    assert [r[1] for r in rows] == [
        "30 ms of 40 ms",  # the slowest case (b): 40 - 10 ms outside its evaluations
        "0.5 ms a posture (2000 postures/s at most)",  # (16 - 12) / 8 ms
    ]
    text = "\n".join(exact_costs.markdown(res, targets=targets))
    assert "would still take 30 ms (target 1 ms)" in text
    assert text.count("| three-link arm") == 2


def test_batch_cost_is_the_median_time_of_the_smallest_batches():
    sizes = [(2, 1.0), (5, 30.0), (2, 2.0), (2, 4.0)]
    assert exact_costs.batch_cost(sizes) == {"frequencies": 2, "median_s": 2.0, "batches": 3}
    assert exact_costs.batch_cost([]) is None
