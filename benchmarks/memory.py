"""Peak memory and time of large requests, each solver in a fresh process under a budget.

``python -m benchmarks.memory [--out DIR] [--budget GB] [--timeout S]`` solves, with each of
the three solvers, 500, 1,000 and 2,000 modes of the ten-link chain
(:func:`benchmarks.analytic_speed.ten_link_chain`) and 10 modes of a 200-link chain
(:func:`benchmarks.workloads.link_chain`), each in its own Python process started with
``memory_budget`` (default 2 GB), and records for each: the outcome (solved, refused by the
budget before allocating, failed), the peak resident memory of the process (its own ``ru_maxrss``),
the solve's wall time and the whole process's. Writes
``memory.md`` and ``memory.json`` into ``DIR`` (default ``reports/memory``: the benchmark
suite replaces ``reports/benchmarks`` as a whole).

Not part of CI: large requests take minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from benchmarks.workloads import ROOT
from flexmodes.blas import BLAS_THREAD_VARIABLES

#: (label, arm, modes) of each request.
REQUESTS: tuple[tuple[str, str, int], ...] = (
    ("ten-link chain, 500 modes", "ten", 500),
    ("ten-link chain, 1000 modes", "ten", 1000),
    ("ten-link chain, 2000 modes", "ten", 2000),
    ("200-link chain, 10 modes", "chain200", 10),
)
SOLVERS = ("analytic", "fem", "exudyn")

#: What a child process runs: one solve, its outcome as one JSON line on stdout.
CHILD = r"""
import json, sys, time
arm_key, solver, modes, budget = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
from flexmodes.errors import CaseError, SolverError
from flexmodes.solvers import solve
if arm_key == "ten":
    from benchmarks.analytic_speed import ten_link_chain
    arm = ten_link_chain()
else:
    from benchmarks.workloads import link_chain
    arm = link_chain(200, seed=0)
from flexmodes.budget import estimate_time
estimate = estimate_time(arm, solver=solver, theory="timoshenko", modes=modes)
t = time.perf_counter()
try:
    r = solve(arm, solver=solver, modes=modes, memory_budget=budget, time_budget=float("inf"))
except (CaseError, SolverError) as exc:
    print(json.dumps({"outcome": type(exc).__name__, "message": str(exc),
                      "solve_s": time.perf_counter() - t, "estimated_s": estimate}))
else:
    print(json.dumps({"outcome": "solved", "message": f"{r.frequencies_hz.size} modes, "
                      f"highest {r.frequencies_hz[-1]:.6g} Hz",
                      "solve_s": time.perf_counter() - t, "estimated_s": estimate}))
import resource
print("PEAK_KB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


@dataclass(frozen=True)
class Measurement:
    """One request with one solver.

    Attributes
    ----------
    request, solver : str
    outcome : str
        ``solved``, the error class that refused it (``BudgetError``, ``OptionError``,
        ``SolverError``), ``timeout`` or ``crashed``.
    message : str
    peak_mb : float
        Peak resident memory of the whole process, MB (1e6 bytes).
    solve_s, process_s : float
        Wall time of the solve call and of the process, s.
    estimated_s : float
        The time budget's estimate of the solve (flexmodes.budget.estimate_time), s.
    """

    request: str
    solver: str
    outcome: str
    message: str
    peak_mb: float
    solve_s: float
    process_s: float
    estimated_s: float


def measure(arm: str, solver: str, modes: int, *, budget: float, timeout: float) -> dict:
    """Run one request in a fresh process; its outcome, peak memory and times."""
    env = {**os.environ, **dict.fromkeys(BLAS_THREAD_VARIABLES, "1")}
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, arm, solver, str(modes), repr(budget)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return {
            "outcome": "timeout",
            "message": f"over {timeout:g} s",
            "peak_mb": float("nan"),
            "solve_s": float("nan"),
            "process_s": time.perf_counter() - t0,
        }
    process_s = time.perf_counter() - t0
    # the child reports its own peak: RUSAGE_CHILDREN would be the largest of all children
    peak_kb = _peak_kb(out)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (err.strip().splitlines() or ["no output"])[-1]
        return {
            "outcome": "crashed",
            "message": f"exit {proc.returncode}: {tail}",
            "peak_mb": peak_kb / 1e3,
            "solve_s": float("nan"),
            "process_s": process_s,
        }
    doc = json.loads(lines[-1])
    doc.update(peak_mb=peak_kb / 1e3, process_s=process_s)
    return doc


def _peak_kb(out: str) -> float:
    for ln in out.splitlines():
        if ln.startswith("PEAK_KB "):
            return float(ln.split()[1])
    return float("nan")


def run(*, budget_gb: float, timeout: float) -> list[Measurement]:
    """Every request with every solver."""
    rows = []
    for label, arm, modes in REQUESTS:
        for solver in SOLVERS:
            doc = measure(arm, solver, modes, budget=budget_gb * 1e9, timeout=timeout)
            m = Measurement(
                request=label,
                solver=solver,
                outcome=doc["outcome"],
                message=doc["message"],
                peak_mb=float(doc["peak_mb"]),
                solve_s=float(doc["solve_s"]),
                process_s=float(doc["process_s"]),
                estimated_s=float(doc.get("estimated_s", float("nan"))),
            )
            print(
                f"{label:28s} {solver:9s} {m.outcome:12s} {m.peak_mb:8.0f} MB "
                f"{m.solve_s:8.2f} s  {m.message}",
                file=sys.stderr,
                flush=True,
            )
            rows.append(m)
    return rows


def markdown(rows: list[Measurement], *, budget_gb: float) -> str:
    """The table of :func:`run`."""
    lines = [
        "# Peak memory and time of large requests",
        "",
        f"Each request in a fresh process with a memory budget of {budget_gb:g} GB, one BLAS "
        "thread; peak = the process's peak resident memory (interpreter and libraries "
        "included, about 100-200 MB); estimated = the time budget's estimate of the solve "
        "(flexmodes.budget.estimate_time, an upper value by design); written by "
        "`python -m benchmarks.memory`.",
        "",
        "| request | solver | outcome | peak (MB) | solve (s) | estimated (s) | process (s) "
        "| detail |",
        "|---|---|---|---:|---:|---:|---:|---|",
    ]
    for m in rows:
        detail = m.message.replace("|", "\\|")
        lines.append(
            f"| {m.request} | {m.solver} | {m.outcome} | {m.peak_mb:.0f} | {m.solve_s:.2f} | "
            f"{m.estimated_s:.3g} | {m.process_s:.2f} | {detail} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.memory", description=__doc__)
    p.add_argument("--out", default=str(ROOT / "reports" / "memory"), metavar="DIR")
    p.add_argument("--budget", type=float, default=2.0, metavar="GB")
    p.add_argument("--timeout", type=float, default=900.0, metavar="S")
    args = p.parse_args(argv)
    rows = run(budget_gb=args.budget, timeout=args.timeout)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "memory.md").write_text(markdown(rows, budget_gb=args.budget))
    (out / "memory.json").write_text(
        json.dumps({"budget_gb": args.budget, "rows": [asdict(m) for m in rows]}, indent=1)
    )
    print(f"wrote {out / 'memory.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
