"""The before/after section: child processes of each tree, interleaved, their summary rows.

Nothing is timed against a threshold: what is checked is that the children import the tree
they were given, that the same tree on both sides gives the same frequencies bit for bit and
a round-by-round ratio, and that every target has its row.
"""

from __future__ import annotations

import pytest

from benchmarks import before_after
from benchmarks.workloads import ROOT

#: A two-call configuration: one round of tiny meshes, one exudyn theory, two exponent points.
TINY = before_after.BeforeAfterConfig(
    rounds=1,
    warmup=0,
    chunks=1,
    chunk_calls=2,
    fem_elements=4,
    exudyn_elements=4,
    exudyn_theories=("euler-bernoulli",),
    exponent_dofs=(300.0, 600.0),
    exponent_rounds=1,
    exponent_fit_from=300.0,
)


def test_rows_of_this_tree_alone(tiny_run):
    results, out = tiny_run
    ba = results["before_after"]
    rows = before_after.summary_rows(ba)
    assert [r[2] for r in rows] == [
        "<= 5 ms",
        "(to report)",
        "(to report)",
        ">= 2x",
        ">= 2x",
        "<= 1.1",
    ]
    assert "back to back" in rows[0][0]
    assert rows[0][3] in ("yes", "NO") and rows[-1][3] in ("yes", "NO")
    assert "(no before tree)" in rows[3][1]
    assert ba["exponent"]["after"] is not None and "before" not in ba["exponent"]
    for kind in ("back_to_back", "repeated", "distinct"):
        for timing in ("after", "after_cpu"):
            t = ba["fem"][kind][timing]
            assert 0.0 < t["min_s"] <= t["median_s"] <= t["max_s"]
    assert "| fem, 4 el/link, timoshenko | repeated |" in (out / "report.md").read_text()


def test_the_same_tree_on_both_sides_agrees_bit_for_bit():
    ba = before_after.measure(
        before_after.BeforeAfterConfig(**{**TINY.__dict__, "before": str(ROOT)})
    )
    for r in (ba["fem"]["distinct"], ba["exudyn"]["euler-bernoulli"]["repeated"]):
        assert r["max_relative_difference"] == 0.0
        assert r["speed_up"]["rounds"] == 1 and r["speed_up"]["median"] > 0.0
        assert r["speed_up_cpu"]["rounds"] == 1 and r["speed_up_cpu"]["median"] > 0.0
    assert ba["exponent"]["before"] is not None
    rows = before_after.summary_rows(ba)
    assert "x (" in rows[3][1] and rows[3][3] in ("yes", "NO")


def test_a_tree_that_imports_another_fem_is_refused(tmp_path):
    """A ``before`` folder without the packages would time this tree twice: refused."""
    config = before_after.BeforeAfterConfig(**{**TINY.__dict__, "before": str(tmp_path)})
    with pytest.raises(RuntimeError, match="imports fem from"):
        before_after.measure(config)
