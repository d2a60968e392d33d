"""Posture maps on dask.distributed: throughput against workers, and what dask costs a task.

The map is the posture map of :mod:`benchmarks.sweeps` (the three-link arm on a grid of
(theta_2, theta_3), ``analytic.sweep``), run three ways, interleaved round after round:
serially in this process (:func:`validation.distributed.run_serial`, the reference), and
with :func:`validation.distributed.run_grid` on a LocalCluster of 1 and of 2 worker
processes (one thread each, loopback). The clusters are started and warmed before the first
round; their start-up is reported apart. The maps must equal the serial one bitwise.

The cost of dask itself is measured on the 2-worker cluster: a batch of tasks that do
nothing (the scheduler's cost a task, round trip included, when the workers are kept
busy), one such task alone (the latency of a task), and ``run_grid`` with a chunk function
that returns zeros at once (all that a chunk costs besides its solves: submission, result
transfer, bookkeeping). From these, :func:`cluster_note` says how the throughput scales on
a cluster and what chunk size keeps dask's share small.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.sweeps import grid
from benchmarks.timing import Timing, paired, ratio
from benchmarks.workloads import three_link


@dataclass(frozen=True)
class DistributedConfig:
    """What the distributed benchmark measures (defaults: the full suite).

    Attributes
    ----------
    angles_deg : tuple of float
        The values of theta_2 and of theta_3 (the map is their product).
    modes : int
    chunk_size : int
        Points a chunk (rounded to whole batches of ``analytic.sweep``).
    workers : tuple of int
        Worker processes of each cluster timed.
    rounds : int
        Interleaved rounds.
    empty_tasks : int
        Tasks of the no-op batch.
    empty_chunks : int
        Chunks of the ``run_grid`` pass without solves.
    """

    angles_deg: tuple[float, ...] = tuple(float(a) for a in range(-150, 151, 10))
    modes: int = 6
    chunk_size: int = 128
    workers: tuple[int, ...] = (1, 2)
    rounds: int = 3
    empty_tasks: int = 2000
    empty_chunks: int = 200


def _nothing(_: int) -> None:
    return None


def _zeros(grid_, chunk) -> np.ndarray:
    return np.zeros((chunk.size, grid_.modes))


def _sweep_grid(config: DistributedConfig):
    from validation.grid import SweepGrid

    a = tuple(config.angles_deg)
    return SweepGrid(three_link(), "timoshenko", config.modes, postures=(a, a))


def task_overhead(client: Any, *, tasks: int) -> dict[str, float]:
    """The scheduler's cost of a task, from ``tasks`` no-op tasks submitted together, and the
    latency of one no-op task alone (median of 20), s."""
    futures = client.map(_nothing, range(8), pure=False)
    client.gather(futures)  # warm: the function is known to every worker
    start = time.perf_counter()
    futures = client.map(_nothing, range(tasks), pure=False)
    client.gather(futures)
    per_task = (time.perf_counter() - start) / tasks
    del futures
    lone = []
    for i in range(20):
        t0 = time.perf_counter()
        client.submit(_nothing, i, pure=False).result()
        lone.append(time.perf_counter() - t0)
    return {"per_task_s": per_task, "latency_s": float(np.median(lone))}


def chunk_overhead(client: Any, config: DistributedConfig) -> dict[str, float]:
    """All that ``run_grid`` costs a chunk besides its solves, s: a grid of
    ``empty_chunks`` chunks of ``chunk_size`` points, each returned as zeros at once."""
    from validation.distributed import run_grid
    from validation.grid import SweepGrid

    angles = tuple(float(x) for x in np.linspace(-150.0, 150.0, config.empty_chunks))
    per_arm = config.chunk_size  # theta_3 values: one chunk for each value of theta_2
    g = SweepGrid(
        three_link(),
        "timoshenko",
        config.modes,
        postures=(angles, tuple(float(x) for x in np.linspace(-150.0, 150.0, per_arm))),
    )
    run_grid(g, client=client, chunk_size=per_arm, evaluate=_zeros)  # warm
    result = run_grid(g, client=client, chunk_size=per_arm, evaluate=_zeros)
    return {
        "chunks": result.chunks,
        "points": g.points,
        "per_chunk_s": result.elapsed_s / result.chunks,
    }


def cluster_note(rate_per_core: float, chunk_size: int, per_chunk_s: float) -> dict[str, Any]:
    """How the map would scale on W workers: a chunk is ``chunk_size / rate`` seconds of
    solves plus ``per_chunk_s`` of dask on the client and scheduler, which serve one chunk at
    a time; so W workers give W x rate x efficiency while W x per_chunk_s stays below the
    chunk's solve time.

    Returns
    -------
    dict
        ``chunk_solve_s``, ``efficiency`` (solves / (solves + dask) for one worker),
        ``workers_before_scheduler_bound`` (chunk_solve_s / per_chunk_s: above this the
        scheduler and client are the bottleneck at this chunk size), and
        ``chunk_for_99_percent`` (points a chunk for dask to take 1 %).
    """
    solve_s = chunk_size / rate_per_core
    return {
        "chunk_solve_s": solve_s,
        "efficiency": solve_s / (solve_s + per_chunk_s),
        "workers_before_scheduler_bound": solve_s / per_chunk_s,
        "chunk_for_99_percent": int(np.ceil(99.0 * per_chunk_s * rate_per_core)),
    }


def measure(config: DistributedConfig) -> dict[str, Any]:
    """Serial and distributed throughput of the posture map, and dask's overheads.

    Returns
    -------
    dict
        ``available`` False (and ``reason``) without the optional extra; else ``postures``,
        ``grid_deg``, ``modes``, ``chunk_size``, ``chunks``, ``workers``, ``start_s`` (each
        cluster's start), ``timings`` (whole map per pass: serial, ``"1 worker"``, ...;
        ``postures_per_s`` of each), ``speed_up`` (each distributed pass over serial, and
        2 workers over 1, round by round), ``bitwise_equal`` (every map equal to the serial
        one), ``task``, ``chunk`` (overheads) and ``note`` (:func:`cluster_note`).
    """
    try:
        from validation.distributed import open_client, run_grid, run_serial
    except ImportError as exc:  # pragma: no cover - the module imports without dask
        return {"available": False, "reason": str(exc)}
    try:
        import distributed  # noqa: F401
    except ImportError:
        return {
            "available": False,
            "reason": "dask.distributed is not installed (pip install 'flexmodes[distributed]')",
        }
    from contextlib import ExitStack

    g = _sweep_grid(config)
    postures = grid(config.angles_deg)
    assert np.array_equal(g.posture_table(), postures)  # the map of benchmarks.sweeps
    maps: dict[str, np.ndarray] = {}
    starts: dict[str, float] = {}
    with ExitStack() as stack:
        clients = {}
        for w in config.workers:
            name = f"{w} worker{'s' if w != 1 else ''}"
            t0 = time.perf_counter()
            client = stack.enter_context(open_client(workers=w))
            client.wait_for_workers(w, timeout=120)
            # warm: import the solver in every worker
            run_grid(_sweep_grid(DistributedConfig(angles_deg=(0.0, 90.0))), client=client)
            starts[name] = time.perf_counter() - t0
            clients[name] = client
        run_serial(_sweep_grid(DistributedConfig(angles_deg=(0.0, 90.0))))
        chunk_counts: dict[str, int] = {}

        def serial() -> None:
            maps["serial"] = run_serial(g, chunk_size=config.chunk_size).frequencies_hz

        def on(name: str):
            def run() -> None:
                r = run_grid(g, client=clients[name], chunk_size=config.chunk_size)
                if not r.complete:
                    raise RuntimeError(f"the map on {name} failed: {r.failures[0].describe()}")
                maps[name] = r.frequencies_hz
                chunk_counts[name] = r.chunks

            return run

        passes = {"serial": serial, **{name: on(name) for name in clients}}
        timings: dict[str, Timing] = paired(passes, rounds=config.rounds, warmup=0)
        biggest = max(clients, key=lambda n: int(n.split()[0]))
        task = task_overhead(clients[biggest], tasks=config.empty_tasks)
        chunk = chunk_overhead(clients[biggest], config)
    n = g.points
    out: dict[str, Any] = {
        "available": True,
        "postures": n,
        "grid_deg": list(config.angles_deg),
        "modes": config.modes,
        "chunk_size": config.chunk_size,
        "chunks": max(chunk_counts.values()),
        "workers": list(config.workers),
        "start_s": starts,
        "bitwise_equal": all(np.array_equal(m, maps["serial"]) for m in maps.values()),
        "timings": {
            name: {
                **t.to_dict(),
                "postures_per_s": {
                    "median": n / t.median_s,
                    "min": n / t.max_s,
                    "max": n / t.min_s,
                },
            }
            for name, t in timings.items()
        },
        "speed_up": {
            f"{name} over serial": ratio(timings["serial"], timings[name]).to_dict()
            for name in clients
        },
        "task": task,
        "chunk": chunk,
    }
    names = list(clients)
    if len(names) >= 2:
        out["speed_up"][f"{names[-1]} over {names[0]}"] = ratio(
            timings[names[0]], timings[names[-1]]
        ).to_dict()
    rate = n / timings["serial"].median_s
    out["note"] = cluster_note(rate, config.chunk_size, chunk["per_chunk_s"])
    out["note"]["rate_per_core"] = rate
    return out
