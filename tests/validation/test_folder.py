"""The report folder is always either the previous report or the new one.

Runs of ``flexmodes report`` in a child process are killed (SIGKILL) at several points: while
solving on the pool, while the pool's workers start, while writing, just before the swap,
between the two renames of the fallback swap, and while the old report is removed. After
each: the folder holds the previous report (or, after the swap, the complete new one), the
next run leaves no stray folder, and no process of the killed run is left. Two concurrent
runs into one folder: the second is refused at once with one line. Ctrl-C: no worker
traceback, the previous report intact. ``--out`` in a place that cannot take a report is
refused before anything is computed.

A kill point is a small patch the child applies to one of its own functions (it kills itself
there); the code under test is unchanged.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import validation.command as command_module
import validation.folder as folder_module
from flexmodes.cli import main
from validation.folder import MARKER, report_folder

ROOT = Path(__file__).resolve().parents[2]

#: A suite of six quick exact solves and one figure.
TINY = """name = "tiny"
modes = 3
[theories]
case = "two_link_paper.toml"
thickenings = [10]
postures = [[0], [45], [90]]
theories = ["timoshenko", "euler-bernoulli"]
"""

#: How long the processes of a killed run may take to end (the kernel's SIGKILL on parent
#: death is immediate; the pool's resource tracker ends when the last worker's pipe closes).
ORPHAN_WAIT_S = 20.0

CHILD = """
import os, signal, sys
{patch}
from flexmodes.cli import main
if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
"""

KILL_SELF = "os.kill(os.getpid(), signal.SIGKILL)"


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _folders(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.is_dir())


def _session(sid: int) -> list[int]:
    """Processes of session ``sid`` still alive (zombies excluded)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            out.append(int(entry.name))
    return out


def _no_orphans(sid: int) -> list[int]:
    deadline = time.monotonic() + ORPHAN_WAIT_S
    while (left := _session(sid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def _run(tmp: Path, out: Path, *, patch: str = "", jobs: int = 1) -> subprocess.CompletedProcess:
    script = tmp / "child.py"
    script.write_text(CHILD.format(patch=textwrap.dedent(patch)))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        [
            sys.executable,
            str(script),
            "report",
            "--suite",
            str(tmp / "tiny.toml"),
            "--out",
            str(out),
            "--jobs",
            str(jobs),
            "--no-progress",
        ],
        cwd=tmp,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    stdout, stderr = proc.communicate(timeout=300)
    done = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    done.sid = proc.pid  # type: ignore[attr-defined]
    return done


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """A report of the tiny suite, written once (in this process)."""
    folder = tmp_path_factory.mktemp("template")
    (folder / "tiny.toml").write_text(TINY)
    out = folder / "rep"
    code = main(
        [
            "report",
            "--suite",
            str(folder / "tiny.toml"),
            "--out",
            str(out),
            "--jobs",
            "1",
            "--no-progress",
        ]
    )
    assert code == 0
    return out


@pytest.fixture
def previous(tmp_path, template):
    """(out, its tree): the previous report, in this test's folder."""
    (tmp_path / "tiny.toml").write_text(TINY)
    out = tmp_path / "rep"
    shutil.copytree(template, out)
    return out, _tree(out)


def _next_run_cleans(out: Path) -> None:
    """What the next run does before computing: take the folder, clean stale runs."""
    with report_folder(out):
        pass
    assert _folders(out.parent) == [out.name]


KILL_POINTS = {
    "while solving on the pool": (
        """
        import validation.runner as r
        _step = r.Progress.step
        def step(self, n=1):
            os.kill(os.getpid(), signal.SIGKILL)
        r.Progress.step = step
        """,
        2,
    ),
    "while the workers start": (
        """
        import concurrent.futures.process as p
        _map = p.ProcessPoolExecutor.map
        def map_(self, *a, **k):
            out = _map(self, *a, **k)
            os.kill(os.getpid(), signal.SIGKILL)
        p.ProcessPoolExecutor.map = map_
        """,
        2,
    ),
    "while writing": (
        """
        import validation.report as rep
        _write = rep._write_table
        calls = []
        def write(table, folder):
            calls.append(1)
            if len(calls) == 2:
                os.kill(os.getpid(), signal.SIGKILL)
            _write(table, folder)
        rep._write_table = write
        """,
        1,
    ),
    "just before the swap": (
        """
        import validation.folder as f
        def exchange(a, b):
            os.kill(os.getpid(), signal.SIGKILL)
        f._exchange = exchange
        """,
        1,
    ),
    "between the two renames of the fallback swap": (
        """
        import validation.folder as f
        f._exchange = lambda a, b: False
        _rename = os.rename
        def rename(src, dst):
            if ".new-" in os.fspath(src):
                os.kill(os.getpid(), signal.SIGKILL)
            _rename(src, dst)
        f.os.rename = rename
        """,
        1,
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("point", list(KILL_POINTS))
def test_a_killed_run_leaves_the_previous_report_and_nothing_else(previous, tmp_path, point):
    out, before = previous
    patch, jobs = KILL_POINTS[point]
    killed = _run(tmp_path, out, patch=patch, jobs=jobs)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    t0 = time.monotonic()
    assert _no_orphans(killed.sid) == []
    print(f"processes of the killed run gone after {time.monotonic() - t0:.2f} s")
    if out.exists():
        assert _tree(out) == before
    else:
        # killed between the renames: the previous report waits beside it, and the next
        # run puts it back before anything else
        assert point == "between the two renames of the fallback swap"
        with report_folder(out):
            assert _tree(out) == before
    _next_run_cleans(out)
    assert _tree(out) == before


@pytest.mark.slow
def test_a_run_killed_while_removing_the_old_report_leaves_the_new_one(previous, tmp_path):
    out, before = previous
    patch = """
    import validation.folder as f
    def rmtree(path, ignore_errors=False):
        os.kill(os.getpid(), signal.SIGKILL)
    f.shutil.rmtree = rmtree
    """
    killed = _run(tmp_path, out, patch=patch)
    assert killed.returncode == -signal.SIGKILL
    after = _tree(out)
    assert after != before and MARKER in after and "index.html" in after  # the new report
    assert _folders(tmp_path) != ["rep"]  # the old one, left aside ...
    _next_run_cleans(out)  # ... is removed by the next run
    assert _tree(out) == after


@pytest.mark.slow
def test_a_second_run_into_the_same_folder_is_refused_at_once(previous, tmp_path):
    out, _ = previous
    started, release = tmp_path / "started", tmp_path / "release"
    patch = f"""
    import time, pathlib
    import validation.suite as s
    _run_suite = s.run_suite
    def run_suite(*a, **k):
        pathlib.Path({str(started)!r}).touch()
        deadline = time.monotonic() + 120
        while not pathlib.Path({str(release)!r}).exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        return _run_suite(*a, **k)
    import validation.command as c
    c.run_suite = run_suite
    """
    script = tmp_path / "holder.py"
    script.write_text(CHILD.format(patch=textwrap.dedent(patch)))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    holder = subprocess.Popen(
        [
            sys.executable,
            str(script),
            "report",
            "--suite",
            str(tmp_path / "tiny.toml"),
            "--out",
            str(out),
            "--jobs",
            "1",
            "--no-progress",
        ],
        cwd=tmp_path,
        env=env,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not started.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert started.exists()
        second = _run(tmp_path, out)
        assert second.returncode == 2
        line = second.stderr.strip()
        assert "\n" not in line and "another flexmodes report is being written" in line
        assert "Traceback" not in line
    finally:
        release.touch()
        _, err = holder.communicate(timeout=300)
    assert holder.returncode == 0, err
    assert _folders(tmp_path) == ["rep"] and (out / "index.html").is_file()


@pytest.mark.slow
def test_ctrl_c_stops_the_pool_cleanly_and_keeps_the_previous_report(previous, tmp_path):
    out, before = previous
    patch = """
    import validation.runner as r
    def step(self, n=1):
        os.kill(os.getpid(), signal.SIGINT)
    r.Progress.step = step
    """
    stopped = _run(tmp_path, out, patch=patch, jobs=2)
    assert stopped.returncode == 130
    assert stopped.stderr.strip() == "flexmodes: interrupted"  # one line, no traceback
    assert _no_orphans(stopped.sid) == []
    assert _tree(out) == before
    assert _folders(tmp_path) == ["rep"]


# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "where",
    [
        lambda tmp: tmp / "afile" / "report",  # under a file
        lambda tmp: Path("/proc/flexmodes-report"),
        lambda tmp: tmp / "afile",  # a file itself
    ],
)
def test_an_out_that_cannot_take_a_report_is_refused_before_computing(
    tmp_path, capsys, monkeypatch, where
):
    (tmp_path / "afile").write_text("x")

    def never(*args, **kwargs):  # pragma: no cover - reached only if the check is missing
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(command_module, "run_suite", never)
    assert main(["report", "--suite", "quick", "--out", str(where(tmp_path))]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexmodes: error:") and "--out" in err and "\n" not in err


def test_a_read_only_place_is_refused(tmp_path, monkeypatch):
    # root may write anywhere on a writable filesystem; a read-only one is simulated where
    # the folder's writability is probed
    def read_only(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(folder_module.tempfile, "mkdtemp", read_only)
    with pytest.raises(folder_module.CaseError, match="not writable: Read-only file system"):
        with report_folder(tmp_path / "rep"):
            pass


def test_stale_folders_of_killed_runs_are_removed_and_a_stranded_report_restored(tmp_path):
    out = tmp_path / "rep"
    stranded = tmp_path / ".rep.old-abc123"
    stranded.mkdir()
    (stranded / MARKER).write_text("x")
    (stranded / "index.html").write_text("old report")
    (tmp_path / ".rep.new-def456").mkdir()
    (tmp_path / ".rep.new-def456" / "half.csv").write_text("partial")
    (tmp_path / ".other.new-1").mkdir()  # another report's: not ours to touch
    with report_folder(out):
        assert (out / "index.html").read_text() == "old report"
    assert _folders(tmp_path) == [".other.new-1", "rep"]


def test_the_fallback_swap_without_rename_exchange(tmp_path, monkeypatch):
    monkeypatch.setattr(folder_module, "_exchange", lambda a, b: False)
    out = tmp_path / "rep"
    for text in ("first", "second"):
        with report_folder(out) as target:
            target.publish(lambda f, text=text: (f / "index.html").write_text(text))
    assert (out / "index.html").read_text() == "second"
    assert _folders(tmp_path) == ["rep"]


def test_rename_exchange_swaps_two_folders(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("a")
    (b / "x").write_text("b")
    if not folder_module._exchange(a, b):
        pytest.skip("this filesystem cannot exchange (the fallback is tested above)")
    assert (a / "x").read_text() == "b" and (b / "x").read_text() == "a"
