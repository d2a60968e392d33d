"""Start-up: the whole-process wall time of ``flexmodes solve`` of a bundled case.

Targets: at most 0.4 s with the exact solver and 0.8 s with fem, from the shell's start of
``python -m flexmodes solve cases/two_link_paper.toml`` to its exit (interpreter start,
imports, reading the case, the solve, printing). Each figure is the median of ``runs`` fresh
processes, after one untimed run that compiles and caches the modules (as an install has them
compiled). With a ``before`` source tree (a ``git archive`` of an older commit, run with the
same interpreter and installed packages), the two trees' runs are interleaved, so that both
meet the same load of the machine; the elapsed time each run prints is recorded beside, to
show that it measures the solve only.

Run on its own: ``python -m benchmarks.startup [--before DIR] [--runs N]``; in the suite it is
the section ``startup``.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.workloads import ROOT

#: Whole-process wall time targets of ``flexmodes solve``, seconds.
TARGETS_S = {"analytic": 0.4, "fem": 0.8}

_ELAPSED = re.compile(r"^\((?P<ms>[0-9.]+) ms\)$", re.MULTILINE)


@dataclass(frozen=True)
class StartupConfig:
    """What to run: the bundled case, the solvers, fresh processes per tree and solver, and
    the source tree to compare with (``None``: this one only)."""

    case: str = "two_link_paper"
    solvers: tuple[str, ...] = ("analytic", "fem")
    runs: int = 5
    before: str | None = None


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def child_env(pycache: Path) -> dict[str, str]:
    """The environment of the timed processes: compiled modules cached (in ``pycache``, not in
    the trees), as an installed package has them; ``PYTHONDONTWRITEBYTECODE`` would make every
    run compile the project's modules again."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(pycache)
    return env


def one_run(tree: Path, solver: str, case: Path, env: dict[str, str]) -> dict[str, float]:
    """One fresh ``python -m flexmodes solve`` from ``tree``: wall and CPU seconds of the
    whole process, and the elapsed time it printed (s)."""
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "flexmodes", "solve", str(case), "--solver", solver],
        cwd=tree,  # the tree's packages come first on sys.path
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - t0
    match = _ELAPSED.search(done.stdout)
    return {
        "wall_s": wall,
        "cpu_s": _children_cpu() - cpu0,
        "printed_s": float(match["ms"]) * 1e-3 if match else float("nan"),
    }


def _package_dir(tree: Path) -> str:
    done = subprocess.run(
        [sys.executable, "-c", "import flexmodes; print(flexmodes.__file__)"],
        cwd=tree,
        capture_output=True,
        text=True,
        check=True,
    )
    return str(Path(done.stdout.strip()).parent.parent)


def _medians(runs: list[dict[str, float]]) -> dict[str, Any]:
    return {
        key: statistics.median(r[key] for r in runs) for key in ("wall_s", "cpu_s", "printed_s")
    } | {"wall_all_s": [r["wall_s"] for r in runs]}


def measure(config: StartupConfig) -> dict[str, Any]:
    """The runs of ``config``, interleaved tree by tree; medians and targets per solver."""
    case = ROOT / "cases" / f"{config.case}.toml"
    trees = {"after": ROOT}
    if config.before:
        trees["before"] = Path(config.before).resolve()
    for name, tree in trees.items():
        found = Path(_package_dir(tree)).resolve()
        if found != tree.resolve():
            raise RuntimeError(f"the {name} tree {tree} imports flexmodes from {found}")
    runs: dict[str, dict[str, list[dict[str, float]]]] = {
        name: {s: [] for s in config.solvers} for name in trees
    }
    with tempfile.TemporaryDirectory(prefix="flexmodes-startup-") as pycache:
        env = child_env(Path(pycache))
        for solver in config.solvers:  # not timed: compiles and caches the modules
            for tree in trees.values():
                one_run(tree, solver, case, env)
        for _ in range(config.runs):
            for solver in config.solvers:
                for name, tree in trees.items():
                    runs[name][solver].append(one_run(tree, solver, case, env))
    out: dict[str, Any] = {
        "case": config.case,
        "runs": config.runs,
        "before": config.before,
        "solvers": {},
    }
    for solver in config.solvers:
        row = {name: _medians(runs[name][solver]) for name in trees}
        row["target_s"] = TARGETS_S.get(solver)
        row["met"] = row["target_s"] is not None and row["after"]["wall_s"] <= row["target_s"]
        out["solvers"][solver] = row
    return out


def summary_rows(st: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(quantity, measured, target, met?) rows for the suite's headline table."""
    rows = []
    for solver, row in st["solvers"].items():
        measured = f"{row['after']['wall_s']:.3g} s, CPU {row['after']['cpu_s']:.3g} s"
        if "before" in row:
            b = row["before"]
            measured += f" (before {b['wall_s']:.3g} s, CPU {b['cpu_s']:.3g} s)"
        target = "-" if row["target_s"] is None else f"<= {row['target_s']:g} s"
        rows.append(
            (
                f"start-up: flexmodes solve {st['case']} --solver {solver}, whole process, "
                f"median of {st['runs']}",
                measured,
                target,
                "yes" if row["met"] else "NO",
            )
        )
    return rows


def table(st: dict[str, Any]) -> str:
    """A Markdown table of the medians: wall and CPU of the process, the printed time."""
    trees = [t for t in ("before", "after") if any(t in r for r in st["solvers"].values())]
    lines = [
        "| solver | tree | wall (s) | CPU (s) | printed elapsed (ms) | target | met |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for solver, row in st["solvers"].items():
        for tree in trees:
            m = row[tree]
            target = "" if row["target_s"] is None else f"{row['target_s']:g} s"
            met = ("yes" if row["met"] else "no") if tree == "after" else ""
            lines.append(
                f"| {solver} | {tree} | {m['wall_s']:.3f} | {m['cpu_s']:.3f} | "
                f"{1e3 * m['printed_s']:.1f} | {target} | {met} |"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.startup``: measure and print the table."""
    from benchmarks.suite import _cpu_snapshot, other_jobs_cores

    p = argparse.ArgumentParser(prog="python -m benchmarks.startup", description=__doc__)
    p.add_argument("--before", default=None, metavar="DIR", help="a source tree to compare")
    p.add_argument("--runs", type=int, default=5, metavar="N", help="processes each (5)")
    p.add_argument("--case", default="two_link_paper", metavar="NAME", help="a bundled case")
    args = p.parse_args(argv)
    t0 = _cpu_snapshot()
    st = measure(StartupConfig(case=args.case, runs=args.runs, before=args.before))
    load = other_jobs_cores(t0, _cpu_snapshot())
    print(table(st))
    if load is not None:
        print(f"\nother processes kept {load:.2f} of {os.cpu_count()} cores busy meanwhile")
    return 0


if __name__ == "__main__":
    sys.exit(main())
