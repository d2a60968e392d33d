"""Sweep grids on a real dask.distributed cluster: a LocalCluster of a scheduler and two
worker processes (one thread each) on the loopback interface, started once for the module.

The grid run on it equals the serial sweep bitwise, through ``run_grid`` and through
``flexmodes sweep --scheduler``; a chunk that fails once is retried and the result is whole;
a chunk that always fails is reported (NaN at its points, ``complete`` False; the command
writes the files marked so and exits 1); a worker killed in a chunk loses nothing. And the
options the command refuses, each in one line.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from sweep_grids import GRID, grid_reference

import analytic
import validation.distributed as vd
from flexmodes.cases import load_case
from flexmodes.cli import main
from validation.bundled import case_path
from validation.grid import chunks, evaluate_chunk, posture_batch

distributed = pytest.importorskip("distributed")

THREE_LINK_CASE = str(case_path("three_link_industrial"))
TWO_LINK_CASE = str(case_path("two_link_paper"))

#: ``GRID`` on the command line: the same axes, k_T = logspace(4, 6, 2) = (1e4, 1e6) exactly.
GRID_ARGS = [
    "--angles=-180:180:7,-180:180:11",
    "--joint",
    "2",
    "--stiffness",
    "1e4:1e6:2",
    "--modes",
    "6",
]


@pytest.fixture(scope="module")
def client():
    with vd.open_client(workers=2) as c:
        c.wait_for_workers(2, timeout=120)
        yield c


def _failing(marker: Path, index: int, *, always: bool):
    """A chunk function that fails at chunk ``index``: once (the first attempt leaves
    ``marker``, the workers share the file system) or always. A local function, so that the
    workers receive it by value."""

    def evaluate(grid, chunk):
        if chunk.index == index and (always or not marker.exists()):
            marker.write_text("failed")
            raise RuntimeError(f"injected failure of chunk {chunk.index}")
        return evaluate_chunk(grid, chunk)

    return evaluate


def test_the_cluster_is_two_one_thread_worker_processes_on_loopback(client):
    workers = client.scheduler_info()["workers"]
    assert len(workers) == 2 and vd.worker_threads(client) == 2
    assert all(w["nthreads"] == 1 for w in workers.values())
    assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
    assert client.scheduler.address.startswith("tcp://127.0.0.1:")
    pids = client.run(os.getpid)
    assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
    # dask's default MALLOC_TRIM_THRESHOLD_=65536 doubles the solver's time: left unset
    assert set(client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_").values()) == {None}
    # Ctrl-C is the command's to handle (the workers would print tracebacks)
    ignored = client.run(lambda: signal.getsignal(signal.SIGINT) == signal.SIG_IGN)
    assert set(ignored.values()) == {True}


def test_a_grid_on_the_cluster_equals_the_serial_sweep_bitwise(client):
    seen = []
    # 192 points: three batches, 0..63 and 64..76 of the first arm and 0..63 of the second
    result = vd.run_grid(GRID, client=client, chunk_size=192, progress=seen.append)
    assert result.complete and not result.retried and result.workers == 2
    assert [(c.start, c.stop) for c in chunks(GRID, 192, batch=posture_batch())] == [
        (0, 141),
        (141, 154),
    ]
    np.testing.assert_array_equal(result.frequencies_hz, grid_reference())
    assert sum(seen) == GRID.points  # the progress saw every point once


def test_a_chunk_that_fails_once_is_retried_and_the_result_is_whole(client, tmp_path):
    marker = tmp_path / "failed-once"
    evaluate = _failing(marker, 1, always=False)
    # 64 points: a chunk a batch, 0..63, 64..76 (the rest of the first arm), 77..140, 141..153
    result = vd.run_grid(GRID, client=client, chunk_size=64, retries=1, evaluate=evaluate)
    assert marker.exists()
    assert result.complete and not result.failures
    assert [(r.chunk.index, r.attempts) for r in result.retried] == [(1, 1)]
    assert "RuntimeError: injected failure of chunk 1" in result.retried[0].error
    np.testing.assert_array_equal(result.frequencies_hz, grid_reference())


def test_a_chunk_that_always_fails_is_reported_and_its_points_are_nan(client, tmp_path):
    evaluate = _failing(tmp_path / "m", 2, always=True)
    result = vd.run_grid(GRID, client=client, chunk_size=64, retries=2, evaluate=evaluate)
    assert not result.complete
    (failure,) = result.failures
    assert (failure.chunk.index, failure.chunk.start, failure.chunk.stop) == (2, 77, 141)
    assert failure.attempts == 3
    assert [r.attempts for r in result.retried] == [1, 2, 3]
    assert result.missing_points == failure.chunk.size
    bad = np.zeros(GRID.points, bool)
    bad[failure.chunk.start : failure.chunk.stop] = True
    assert np.isnan(result.frequencies_hz[bad]).all()
    np.testing.assert_array_equal(result.frequencies_hz[~bad], grid_reference()[~bad])


def test_a_result_of_the_wrong_shape_is_a_failure_not_data(client):
    result = vd.run_grid(
        GRID, client=client, chunk_size=10**6, retries=0, evaluate=lambda g, c: np.zeros(3)
    )
    assert not result.complete and np.isnan(result.frequencies_hz).all()
    assert "returned shape (3,)" in result.failures[0].error


def test_flexmodes_sweep_on_a_scheduler_writes_the_serial_grid(client, tmp_path, capsys):
    prefix = tmp_path / "g"
    argv = ["sweep", THREE_LINK_CASE, *GRID_ARGS, "--out", str(prefix), "--no-progress"]
    assert main([*argv, "--scheduler", client.scheduler.address, "--chunk-size", "100"]) == 0
    err = capsys.readouterr().err
    assert f"{GRID.points} points on {client.scheduler.address}" in err
    with open(prefix.with_suffix(".csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["k_T N m/rad", "theta_2 deg", "theta_3 deg", "mode 1 Hz"]
    values = np.array(rows[1:], dtype=float)  # repr() of each float: read back exactly
    np.testing.assert_array_equal(values[:, :3], GRID.coordinates())
    np.testing.assert_array_equal(values[:, 3:], grid_reference())
    doc = json.loads(prefix.with_suffix(".json").read_text())
    assert doc["kind"] == "grid" and doc["complete"] is True and doc["failed_chunks"] == []
    assert doc["dims"] == ["k_T", "theta_2", "theta_3"] and doc["joints"] == [2]
    assert doc["shape"] == [2, 7, 11] and doc["execution"]["worker_threads"] == 2
    with np.load(prefix.with_suffix(".npz")) as z:
        np.testing.assert_array_equal(z["frequencies_hz"], grid_reference().reshape(2, 7, 11, 6))
        np.testing.assert_array_equal(z["k_T"], [1e4, 1e6])
        assert bool(z["complete"])


def test_a_posture_map_on_the_cluster_writes_the_serial_commands_csv(client, tmp_path):
    # the same posture map with and without the cluster: the same bytes
    common = ["sweep", TWO_LINK_CASE, "--angles=-180:180:100", "--modes", "4"]
    assert main([*common, "--out", str(tmp_path / "serial")]) == 0
    remote = ["--scheduler", client.scheduler.address, "--chunk-size", "30", "--no-progress"]
    assert main([*common, "--out", str(tmp_path / "remote"), *remote]) == 0
    serial, remote_csv = (tmp_path / "serial.csv").read_bytes(), (tmp_path / "remote.csv")
    assert remote_csv.read_bytes() == serial
    doc = json.loads((tmp_path / "remote.json").read_text())
    assert doc["kind"] == "postures" and doc["execution"]["chunks"] == 2  # 64 + 36 postures


def test_a_stiffness_sweep_on_the_cluster_writes_the_serial_commands_csv(client, tmp_path):
    common = ["sweep", TWO_LINK_CASE, "--joint", "1,2", "--stiffness", "1e1:1e9:9"]
    assert main([*common, "--out", str(tmp_path / "serial")]) == 0
    remote = ["--scheduler", client.scheduler.address, "--no-progress"]
    assert main([*common, "--out", str(tmp_path / "remote"), *remote]) == 0
    assert (tmp_path / "remote.csv").read_bytes() == (tmp_path / "serial.csv").read_bytes()
    doc = json.loads((tmp_path / "remote.json").read_text())
    assert doc["kind"] == "stiffness" and doc["joints"] == [1, 2] and "angles_deg" in doc


def test_an_incomplete_grid_is_written_marked_and_exits_1(client, tmp_path, monkeypatch, capsys):
    failing = _failing(tmp_path / "m", 1, always=True)
    monkeypatch.setattr(vd, "run_grid", functools.partial(vd.run_grid, evaluate=failing))
    prefix = tmp_path / "p"
    argv = ["sweep", TWO_LINK_CASE, "--angles=-180:180:100", "--modes", "2", "--out", str(prefix)]
    remote = ["--scheduler", client.scheduler.address, "--retries", "1", "--no-progress"]
    assert main([*argv, *remote, "--chunk-size", "64"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    warnings = [line for line in lines if line.startswith("flexmodes: warning:")]
    assert len(warnings) == 2 and "chunk 1 (points 64..99) failed once" in warnings[0]
    assert lines[-1].startswith("flexmodes: solver analytic: sweep incomplete: 1 chunk of 2")
    assert '"complete": false' in lines[-1] and str(prefix.with_suffix(".csv")) in lines[-1]
    doc = json.loads(prefix.with_suffix(".json").read_text())
    assert doc["complete"] is False
    assert doc["failed_chunks"] == [
        {
            "chunk": 1,
            "points": [64, 99],
            "attempts": 2,
            "error": "RuntimeError: injected failure of chunk 1",
        }
    ]
    rows = np.array(doc["rows"], dtype=float)  # null -> NaN
    assert np.isnan(rows[64:, 1:]).all() and np.isfinite(rows[:64]).all()
    # the chunk that delivered is the serial sweep's first batch
    expected = analytic.sweep(
        load_case(TWO_LINK_CASE), np.linspace(-180, 180, 100)[:, None], modes=2
    )
    np.testing.assert_array_equal(rows[:64, 1:], expected[:64])


def test_an_unreachable_scheduler_is_one_line_and_exit_1(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(vd, "CONNECT_TIMEOUT_S", 0.5)
    out = ["--out", str(tmp_path / "x"), "--no-progress"]
    argv = ["sweep", TWO_LINK_CASE, "--angles=0:90:3", "--scheduler", "tcp://127.0.0.1:9", *out]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexmodes: solver analytic: cannot reach the dask scheduler at ")
    assert "\n" not in err and not (tmp_path / "x.csv").exists()


def test_without_the_extra_the_options_are_refused_naming_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    argv = ["sweep", TWO_LINK_CASE, "--angles=0:90:3", "--workers", "2"]
    assert main([*argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--workers" in err and "pip install 'flexmodes[distributed]'" in err


@pytest.mark.parametrize(
    "argv",
    [
        ["--angles=0:90:3", "--workers", "0"],
        ["--angles=0:90:3", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"],
        ["--angles=0:90:3", "--scheduler", "127.0.0.1:8786"],
        ["--angles=0:90:3", "--scheduler", "http://127.0.0.1:8786"],
        ["--angles=0:90:3", "--retries", "1"],
        ["--angles=0:90:3", "--workers", "1", "--retries", "-1"],
        ["--angles=0:90:3", "--chunk-size", "0"],
        ["--angles=0:90:3", "--payload=-1:2:3"],
        ["--angles=0:90:3", "--payload", "0:2"],
        ["--angles=0:90:3", "--payload", "0:2:3", "--figure", "f.png"],
        ["--payload", "0:2:3", "--figure", "f.png"],
        ["--angles=0:90:400", "--joint", "1", "--stiffness", "1:1e3:300"],
        ["--payload", "0:2:3", "--joint", "1"],
        ["--payload", "0:2:3", "--angles=0:90:3", "--posture", "10"],
    ],
)
def test_bad_grid_and_distribution_options_are_refused_with_one_line(argv, capsys, tmp_path):
    code = main(["sweep", TWO_LINK_CASE, *argv, "--out", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexmodes: error:") and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def test_a_worker_killed_in_a_chunk_loses_no_point(client, tmp_path):
    # the nanny restarts the worker and the scheduler gives its task to the worker alive:
    # recomputed by dask itself, nothing for run_grid to retry (the last test of the module:
    # the cluster is closed while the new worker starts)
    marker = tmp_path / "killed"
    arm = load_case(TWO_LINK_CASE)
    grid = vd.SweepGrid(arm, "timoshenko", 2, postures=(tuple(np.linspace(-180, 180, 100)),))

    def evaluate(grid, chunk):
        if chunk.index == 1 and not marker.exists():
            marker.write_text("killed")
            os._exit(1)
        return evaluate_chunk(grid, chunk)

    result = vd.run_grid(grid, client=client, chunk_size=64, retries=0, evaluate=evaluate)
    assert marker.exists() and result.complete and not result.retried
    expected = analytic.sweep(arm, grid.posture_table(), modes=2)
    np.testing.assert_array_equal(result.frequencies_hz, expected)
