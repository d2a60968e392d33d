"""The start-up section: fresh processes of ``flexmodes solve``, their rows in the summary.

Nothing is timed against a threshold; the one order checked is that a solve's printed
``elapsed_s`` lies within the lifetime of the process that printed it.
"""

from __future__ import annotations

import pytest

from benchmarks import startup


def test_startup_rows_and_printed_time_within_the_process(tiny_run):
    results, out = tiny_run
    st = results["startup"]
    row = st["solvers"]["analytic"]
    after = row["after"]
    assert 0.0 < after["printed_s"] < after["wall_s"]
    assert 0.0 < after["cpu_s"]
    assert row["target_s"] == startup.TARGETS_S["analytic"]
    assert row["met"] == (after["wall_s"] <= row["target_s"])
    (summary,) = startup.summary_rows(st)
    assert summary[2] == "<= 0.4 s" and summary[3] in ("yes", "NO")
    assert "| analytic | after |" in (out / "report.md").read_text()


def test_a_tree_that_imports_another_flexmodes_is_refused(tmp_path):
    """A ``before`` folder without the packages would time this tree twice: refused."""
    config = startup.StartupConfig(solvers=("analytic",), runs=1, before=str(tmp_path))
    with pytest.raises(RuntimeError, match="imports flexmodes from"):
        startup.measure(config)


def test_the_timed_processes_cache_compiled_modules(tmp_path):
    env = startup.child_env(tmp_path)
    assert "PYTHONDONTWRITEBYTECODE" not in env
    assert env["PYTHONPYCACHEPREFIX"] == str(tmp_path)
