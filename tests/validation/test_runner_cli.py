"""The runner (failures captured, each task solved once, the process pool) and the
``flexmodes report`` command line."""

from __future__ import annotations

import numpy as np

from flexmodes.cases import load_case
from flexmodes.cli import main
from flexmodes.results import ModalResult
from validation.bundled import cases_dir
from validation.runner import Failure, SolveTask, pool_runner, serial_runner

CANTILEVER = load_case(cases_dir() / "cantilever_slender.toml")


def test_a_failing_task_becomes_a_failure_and_the_rest_still_solve():
    bad = SolveTask(CANTILEVER, "fem", "timoshenko", modes=0)  # refused: modes >= 1
    good = SolveTask(CANTILEVER, "fem", "timoshenko", modes=3)
    out = serial_runner()([bad, good])
    assert isinstance(out[0], Failure) and out[0].kind == "error"
    assert "modes" in out[0].message and "fem" in out[0].describe()
    assert isinstance(out[1], ModalResult) and out[1].n_modes == 3


def test_the_pool_gives_the_serial_answers_in_order_and_solves_each_task_once():
    tasks = [
        SolveTask(CANTILEVER, "fem", th, modes=4, elements=n)
        for th in ("timoshenko", "euler-bernoulli")
        for n in (4, 8)
    ]
    serial = serial_runner()(tasks)
    with pool_runner(jobs=2) as run:
        pooled = run([*tasks, tasks[0]])
        again = run(tasks[:1])
    for a, b in zip(serial, pooled, strict=False):
        np.testing.assert_array_equal(a.frequencies_hz, b.frequencies_hz)
    assert pooled[-1] is pooled[0]  # the repeated task was not solved again
    assert again[0] is pooled[0]  # nor in a later call (the cache spans studies)


def test_report_command_writes_a_report_and_exits_0(tmp_path, capsys):
    suite = tmp_path / "tiny.toml"
    suite.write_text(
        'name = "tiny"\nmodes = 3\n[theories]\ncase = "two_link_paper.toml"\n'
        'thickenings = [10]\npostures = [[45]]\ntheories = ["timoshenko", "euler-bernoulli"]\n'
    )
    out = tmp_path / "rep"
    code = main(
        ["report", "--suite", str(suite), "--out", str(out), "--jobs", "1", "--no-progress"]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    assert "1 of 1 cross-checks pass" in err  # T <= EB: the only check of this suite
    assert (out / "index.html").is_file() and (out / "data" / "theories_x10.csv").is_file()


def test_report_command_refuses_bad_input_with_exit_2_and_one_line(tmp_path, capsys):
    for argv in (
        ["report", "--suite", "no-such-suite"],
        ["report", "--jobs", "0"],
        ["report", "--out", str(tmp_path)],  # exists, holds something that is not a report
    ):
        (tmp_path / "keep.txt").write_text("x")
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("flexmodes: error:") and "\n" not in err
        assert "Traceback" not in err
