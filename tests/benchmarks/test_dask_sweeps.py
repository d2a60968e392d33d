"""The dask section of the benchmark suite, without a cluster: the scaling note's arithmetic
and the report of a results dict shaped as ``benchmarks.dask_sweeps.measure`` returns it
(the measurement itself starts two clusters and is run on demand, ``python -m benchmarks``).
Nothing here times anything for an assertion."""

from __future__ import annotations

import math

import pytest

from benchmarks import dask_sweeps, report


def test_the_cluster_note_is_solves_over_solves_plus_dask():
    # 100 postures/s, chunks of 100 postures: 1 s of solves against 10 ms of dask a chunk
    note = dask_sweeps.cluster_note(100.0, 100, 0.01)
    assert note["chunk_solve_s"] == pytest.approx(1.0)
    assert note["efficiency"] == pytest.approx(1.0 / 1.01)
    assert note["workers_before_scheduler_bound"] == pytest.approx(100.0)
    # dask at 1 %: 0.01 s / (c / 100 + 0.01 s) = 0.01 -> c = 99 postures
    assert note["chunk_for_99_percent"] == 99


def _timing(median_s: float, postures: int) -> dict:
    return {
        "median_s": median_s,
        "min_s": median_s,
        "max_s": median_s,
        "repeats": 1,
        "samples_s": [median_s],
        "postures_per_s": {"median": postures / median_s, "min": 0.0, "max": 0.0},
    }


def _results(equal: bool) -> dict:
    n = 256
    ratio = {"median": 1.8, "min": 1.8, "max": 1.8, "rounds": 1}
    return {
        "available": True,
        "postures": n,
        "grid_deg": [float(a) for a in range(16)],
        "modes": 6,
        "chunk_size": 128,
        "chunks": 2,
        "workers": [1, 2],
        "start_s": {"1 worker": 3.0, "2 workers": 4.0},
        "bitwise_equal": equal,
        "timings": {
            "serial": _timing(1.0, n),
            "1 worker": _timing(1.05, n),
            "2 workers": _timing(0.55, n),
        },
        "speed_up": {
            "1 worker over serial": {**ratio, "median": 0.95},
            "2 workers over serial": ratio,
            "2 workers over 1 worker": ratio,
        },
        "task": {"per_task_s": 0.001, "latency_s": 0.004},
        "chunk": {"chunks": 50, "points": 6400, "per_chunk_s": 0.005},
        "note": {**dask_sweeps.cluster_note(256.0, 128, 0.005), "rate_per_core": 256.0},
    }


@pytest.mark.parametrize("equal", [True, False])
def test_the_summary_has_a_throughput_row_a_cluster_size_and_the_bitwise_check(equal):
    rows = report.distributed_rows(_results(equal))
    names = [r[0] for r in rows]
    assert any("1 worker" in n for n in names) and any("2 workers" in n for n in names)
    check = next(r for r in rows if r[0] == "dask maps equal the serial map")
    assert check[2] == "bitwise" and check[3] == ("yes" if equal else "NO")
    assert any("256 postures/s" in r[1] for r in rows)


def test_the_markdown_section_gives_the_overheads_and_the_cluster_note():
    md = "\n".join(report.distributed_markdown(_results(True)))
    assert md.startswith("## Posture map on dask.distributed")
    assert "1 ms each in a batch" in md and "5 ms a chunk" in md
    note = dask_sweeps.cluster_note(256.0, 128, 0.005)
    assert f"{note['workers_before_scheduler_bound']:.0f} workers" in md
    assert f"chunks of {math.ceil(99 * 0.005 * 256)} postures" in md


def test_without_the_extra_the_section_says_why():
    skipped = {"available": False, "reason": "dask.distributed is not installed"}
    assert report.distributed_rows(skipped)[0][1].startswith("not run: dask.distributed")
    assert "Not run: dask.distributed is not installed." in report.distributed_markdown(skipped)
