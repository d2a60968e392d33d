"""The suite end to end on a tiny configuration: every section runs, the report is whole.

What is checked is plumbing and logic, not speed: the report's files and headings, the
targets' bisection (the fem mesh chosen for 1e-6 is the smallest that reaches it), the
parallel posture map equal to the serial one, the profile's before/after children importing
the fem they were given, and the command line's refusals.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from benchmarks import report
from benchmarks.__main__ import EXIT_INPUT, main
from benchmarks.workloads import Setting, run, three_link, worst_error

#: The serial and parallel maps run the same code on the same inputs with one BLAS thread
#: each, so they agree to the last bit; a tolerance of a few ulps leaves room for nothing else.
SAME_MAP = 1e-15


def test_report_files_and_sections(tiny_run):
    _, out = tiny_run
    md = (out / "report.md").read_text()
    for heading in (
        "## Summary",
        "## Start-up",
        "## fem and exudyn: fixed costs, before and after",
        "## Work-precision",
        "## The exact solver's time, part by part",
        "## Scaling",
        "## Posture map",
        "## Profile and fix",
    ):
        assert heading in md
    for fig in ("work_precision", "scaling", "sweep"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 1000
    data = json.loads((out / "results.json").read_text())
    assert set(data) >= {
        "meta",
        "startup",
        "before_after",
        "work_precision",
        "exact_costs",
        "scaling",
        "sweeps",
        "profile",
    }
    assert data["meta"]["mode"] == "test"
    assert set(data["meta"]["section_s"]) == {
        "startup",
        "before_after",
        "work_precision",
        "exact_costs",
        "scaling",
        "sweeps",
        "profile",
    }


def test_every_timing_is_a_median_within_its_spread(tiny_run):
    results, _ = tiny_run
    timings = [p["timing"] for c in results["work_precision"]["cases"] for p in c["points"]]
    for curve in ("links", "modes", "fem"):
        timings += [r["timing"] for r in results["scaling"][curve]["rows"]]
    for t in timings:
        assert 0.0 < t["min_s"] <= t["median_s"] <= t["max_s"]
        assert t["repeats"] == len(t["samples_s"]) >= 1


def test_fem_mesh_for_the_target_is_the_smallest(tiny_run):
    results, _ = tiny_run
    wp = results["work_precision"]
    case = wp["cases"][0]
    target = wp["targets"]["fem"]
    n = case["ratios"]["settings"]["fem"]["elements"]
    arm = three_link(tuple(case["posture_deg"]))
    ref = np.asarray(case["reference"]["frequencies_hz"])

    def error(elements: int) -> float:
        r = run(Setting("fem", elements=elements), arm, theory=case["theory"], modes=wp["modes"])
        return worst_error(r.frequencies_hz, ref)[0]

    assert error(n) <= target < error(n - 1)
    ratio = case["ratios"]["fem_over_exact"]
    assert ratio is not None and math.isfinite(ratio["median"]) and ratio["median"] > 0.0


def test_reference_methods_agree(tiny_run):
    results, _ = tiny_run
    # the two exact methods check each other; far apart, no error below it would mean anything
    assert results["work_precision"]["cases"][0]["reference"]["methods_differ"] < 1e-9


def test_parallel_map_equals_serial(tiny_run):
    results, _ = tiny_run
    sw = results["sweeps"]
    assert sw["postures"] == 4 and sw["max_difference"] <= SAME_MAP
    f = np.asarray(sw["frequencies_hz"])
    assert f.shape == (2, 2, sw["modes"]) and np.all(np.diff(f, axis=2) >= 0.0)


def test_profile_compares_fem_before_and_after(tiny_run):
    results, _ = tiny_run
    pr = results["profile"]
    assert pr["slowest"]["profile"]["total_s"] > 0.0
    assert pr["target"]["workload"]["setting"]["solver"] == "fem"
    ba = pr["before_after"]
    if "error" in ba:  # a clone without the before commit: the report says so
        assert "git archive" in ba["error"]
    else:
        assert ba["before"]["profile"]["rows"] and ba["after"]["profile"]["rows"]
        assert ba["speed_up"]["rounds"] == 1


def test_command_line_refuses_bad_options(capsys):
    assert main(["--sections", "work_precision,nonsense"]) == EXIT_INPUT
    assert "nonsense" in capsys.readouterr().err
    assert main(["--jobs", "1", "--sections", "sweeps"]) == EXIT_INPUT
    with pytest.raises(SystemExit):
        main(["--no-such-option"])


def test_summary_states_the_compiled_speed_targets(tiny_run):
    """The summary has a row for each speed target of the exact solver (10 modes of the
    three-link arm, 200 modes of the ten-link chain, the parallel posture map), with the
    target and whether it is met, and says which engine ran (for the compile-time row)."""
    results, _ = tiny_run
    scaling = copy.deepcopy(results["scaling"])
    # the tiny run stops at 12 modes: a 200-mode point as the full run measures it
    scaling["modes"]["rows"].append({"modes": 200, "timing": {"median_s": 0.25}})
    rows = {r[0]: r for r in report.summary_rows({**results, "scaling": scaling})}
    targets = {r[2] for r in rows.values()}
    assert {"<= 1 ms", "<= 100 ms", ">= 10000 postures/s"} <= targets
    (chain,) = [r for name, r in rows.items() if name.startswith("exact, 200 modes")]
    assert chain[1:] == ("250 ms", "<= 100 ms", "NO")
    assert any(name.startswith("exact solver's compile time") for name in rows)
