"""The benchmark suite: which sections run with which settings, and running them.

:data:`FULL` is the suite of ``python -m benchmarks`` (about ten minutes on the 2-core
machine), :data:`QUICK` a smoke run of ``--quick`` (under a minute). :func:`run` runs the
sections of a :class:`SuiteConfig` in order and returns their results as one plain dict, which
:func:`benchmarks.report.write` turns into the report.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from benchmarks import (
    before_after,
    dask_sweeps,
    exact_costs,
    profiling,
    scaling,
    startup,
    sweeps,
    work_precision,
)
from benchmarks.workloads import ROOT
from flexmodes.blas import blas_threads

SECTIONS: tuple[str, ...] = (
    "startup",
    "before_after",
    "work_precision",
    "exact_costs",
    "scaling",
    "sweeps",
    "distributed",
    "profile",
)

#: BLAS threads of every timed call in this process and in the children of the profile (the
#: pool workers of the posture map have one each too). The exact solver limits itself to one;
#: fem and exudyn would otherwise run the BLAS on both cores, where a core taken by another
#: job turns the threads' spinning into slowdowns of 10 to 1000 times (seen on this machine),
#: so that their times would measure the neighbours. One thread is also the like-for-like
#: comparison with the exact solver.
BLAS_THREADS = 1


@dataclass(frozen=True)
class SuiteConfig:
    """Settings of every section, and which sections run.

    ``profile`` needs the timings of the others: it profiles the slowest call they made, so it
    runs only with at least one of ``work_precision`` and ``scaling``.
    """

    mode: str
    work_precision: work_precision.WorkPrecisionConfig = field(
        default_factory=work_precision.WorkPrecisionConfig
    )
    scaling: scaling.ScalingConfig = field(default_factory=scaling.ScalingConfig)
    sweeps: sweeps.SweepConfig = field(default_factory=sweeps.SweepConfig)
    distributed: dask_sweeps.DistributedConfig = field(
        default_factory=dask_sweeps.DistributedConfig
    )
    profile: profiling.ProfileConfig = field(default_factory=profiling.ProfileConfig)
    exact_costs: exact_costs.ExactCostsConfig = field(default_factory=exact_costs.ExactCostsConfig)
    startup: startup.StartupConfig = field(default_factory=startup.StartupConfig)
    before_after: before_after.BeforeAfterConfig = field(
        default_factory=before_after.BeforeAfterConfig
    )
    sections: tuple[str, ...] = SECTIONS

    def __post_init__(self) -> None:
        unknown = [s for s in self.sections if s not in SECTIONS]
        if unknown:
            raise ValueError(
                f"sections must be among {', '.join(SECTIONS)}; got {', '.join(unknown)}"
            )


FULL = SuiteConfig(mode="full")

QUICK = SuiteConfig(
    mode="quick",
    work_precision=work_precision.WorkPrecisionConfig(
        postures=((45.0, 90.0),),
        rtols=(1e-4, 1e-8, 1e-12),
        fem_elements=(2, 4, 8, 16, 32),
        exudyn_elements=(2, 4, 8, 16, 32),
        budget_s=0.2,
        least=2,
        most=5,
        rounds=3,
    ),
    scaling=scaling.ScalingConfig(
        links=(1, 2, 3, 5, 10),
        links_fit_from=3,
        modes=(10, 20, 50),
        modes_fit_from=20,
        fem_dofs=(1e3, 3e3, 1e4, 3e4),
        fem_fit_from=3e3,
        budget_s=0.3,
        least=2,
        most=5,
    ),
    sweeps=sweeps.SweepConfig(
        angles_deg=(-150.0, -100.0, -50.0, 0.0, 50.0, 100.0, 150.0), rounds=2
    ),
    distributed=dask_sweeps.DistributedConfig(
        angles_deg=tuple(float(a) for a in range(-150, 151, 25)),
        chunk_size=64,
        rounds=1,
        empty_tasks=200,
        empty_chunks=20,
    ),
    profile=profiling.ProfileConfig(rounds=1),
    exact_costs=exact_costs.ExactCostsConfig(
        theories=("timoshenko",), chain_modes=20, map_postures=16, repeats=3
    ),
    startup=startup.StartupConfig(runs=3),
    before_after=before_after.BeforeAfterConfig(
        rounds=3,
        warmup=1,
        chunks=2,
        chunk_calls=5,
        exponent_dofs=(1e4, 3e4),
        exponent_rounds=1,
    ),
)


def _git(*args: str) -> str:
    try:
        done = subprocess.run(
            ["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True
        )
    except (OSError, subprocess.CalledProcessError):
        return ""
    return done.stdout.strip()


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    """Where and on what the suite ran: commit, CPU, versions, BLAS."""
    import numpy
    import scipy
    from threadpoolctl import threadpool_info

    try:
        import exudyn

        exudyn_version = getattr(exudyn, "__version__", "?")
    except ImportError:  # pragma: no cover - exudyn is a dependency
        exudyn_version = "not installed"
    blas = [
        f"{p.get('internal_api')} {p.get('version')} ({p.get('num_threads')} threads)"
        for p in threadpool_info()
        if p.get("user_api") == "blas"
    ]
    status = _git("status", "--porcelain", "--", "analytic", "fem", "flexmodes", "benchmarks")
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": _git("rev-parse", "--short", "HEAD") or "unknown",
        "dirty": bool(status),
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "exudyn": exudyn_version,
        "blas": ", ".join(blas) or "unknown",
    }


def _cpu_snapshot() -> tuple[float, float | None, float]:
    """(wall s, CPU s busy on the whole machine or None, CPU s of this process and its
    finished children)."""
    own = os.times()
    mine = own.user + own.system + own.children_user + own.children_system
    try:
        with open("/proc/stat", encoding="utf-8") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return time.perf_counter(), None, mine
    # user nice system idle iowait irq softirq steal ...: all but idle and iowait are busy
    busy = sum(fields[:8]) - fields[3] - fields[4]
    return time.perf_counter(), busy / os.sysconf("SC_CLK_TCK"), mine


def other_jobs_cores(before: tuple, after: tuple) -> float | None:
    """Mean number of cores busy with other processes between two :func:`_cpu_snapshot`."""
    wall = after[0] - before[0]
    if before[1] is None or after[1] is None or wall <= 0.0:
        return None
    return max(0.0, ((after[1] - before[1]) - (after[2] - before[2])) / wall)


def candidates(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Every timed call of the work-precision and scaling sections, for the profile."""
    out = []
    wp = results.get("work_precision")
    for case in wp["cases"] if wp else []:
        for p in [case["exact_default"], *case["points"]]:
            if p["failed"] is None:
                out.append({"workload": p["workload"], "median_s": p["timing"]["median_s"]})
    sc = results.get("scaling")
    for curve in ("links", "modes", "fem") if sc else ():
        for r in sc[curve]["rows"]:
            out.append({"workload": r["workload"], "median_s": r["timing"]["median_s"]})
    return out


#: Other processes' load (cores) below which the machine counts as quiet for
#: :func:`wait_for_quiet`.
QUIET_CORES = 0.25


def wait_for_quiet(*, limit_s: float, log: Callable[[str], None], probe_s: float = 3.0) -> float:
    """Wait, at most ``limit_s``, until other processes use less than :data:`QUIET_CORES`.

    The machine is shared; a section started while another job holds a core measures the
    neighbour (the parallel posture map loses its second core outright). Returns the other
    processes' load of the last probe (cores; 0 where /proc/stat is not readable).
    """
    deadline = time.perf_counter() + limit_s
    waited = False
    while True:
        before = _cpu_snapshot()
        time.sleep(probe_s)
        load = other_jobs_cores(before, _cpu_snapshot())
        if load is None:
            return 0.0
        if load < QUIET_CORES or time.perf_counter() >= deadline:
            if waited:
                log(f"  other processes now on {load:.2f} cores")
            return load
        if not waited:
            log(f"  waiting for a quiet machine (other processes on {load:.2f} cores)")
            waited = True


def run(
    config: SuiteConfig,
    *,
    log: Callable[[str], None] | None = None,
    wait_quiet_s: float = 0.0,
) -> dict[str, Any]:
    """Run the sections of ``config`` in order; returns their results and ``meta``.

    Parameters
    ----------
    config : SuiteConfig
    log : callable, optional
        Receives one line as each section starts and ends (default: standard error).
    wait_quiet_s : float
        Before each section, wait up to this long for other processes to leave the cores
        (:func:`wait_for_quiet`); 0 starts at once.
    """
    if log is None:

        def log(line: str) -> None:
            print(line, file=sys.stderr, flush=True)

    start = time.perf_counter()
    results: dict[str, Any] = {"meta": {"mode": config.mode, **machine()}}
    steps: dict[str, Callable[[], dict[str, Any]]] = {
        "work_precision": lambda: work_precision.measure(config.work_precision),
        "exact_costs": lambda: exact_costs.measure(config.exact_costs),
        "scaling": lambda: scaling.measure(config.scaling),
        "sweeps": lambda: sweeps.measure(config.sweeps),
        "distributed": lambda: dask_sweeps.measure(config.distributed),
        "profile": lambda: profiling.measure(candidates(results), config.profile),
        "startup": lambda: startup.measure(config.startup),
        "before_after": lambda: before_after.measure(config.before_after),
    }
    durations: dict[str, float] = {}
    others: dict[str, float | None] = {}
    for name in SECTIONS:
        if name not in config.sections:
            continue
        if name == "profile" and not candidates(results):
            log("profile: skipped (it profiles calls of work_precision or scaling; none ran)")
            continue
        if wait_quiet_s > 0.0:
            wait_for_quiet(limit_s=wait_quiet_s, log=log)
        log(f"{name}: running")
        t0 = _cpu_snapshot()
        with blas_threads(BLAS_THREADS):
            results[name] = steps[name]()
        t1 = _cpu_snapshot()
        durations[name] = t1[0] - t0[0]
        others[name] = other_jobs_cores(t0, t1)
        busy = "" if others[name] is None else f", other jobs on {others[name]:.2f} cores"
        log(f"{name}: done in {durations[name]:.1f} s{busy}")
    results["meta"]["section_s"] = durations
    # The machine is shared: a section that ran while other jobs kept a core busy had one
    # core less, and its parallel numbers say so.
    results["meta"]["other_jobs_cores"] = others
    results["meta"]["elapsed_s"] = time.perf_counter() - start
    return results
