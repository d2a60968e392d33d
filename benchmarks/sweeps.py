"""Posture maps: how many postures a second the exact solver gives, serially and on a pool.

The map is the three-link arm on a grid of (theta_2, theta_3), the first ``modes`` natural
frequencies of each posture from ``analytic.sweep`` (the exact solver's posture-map call:
frequencies without mode shapes, which a map does not need). It is computed serially in this
process and on a process pool of ``jobs`` workers, each with one BLAS thread (spawned with
OMP/OPENBLAS/MKL_NUM_THREADS=1: a multithreaded BLAS in each worker oversubscribes the cores,
which on the 2-core machine cost up to a thousandfold), the grid cut into a few chunks a
worker so the load stays balanced.
Serial and parallel passes alternate, round after round; the pool is started and warmed
before the first round and its start-up time is reported apart.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.timing import paired, ratio
from benchmarks.workloads import three_link
from flexmodes.blas import one_blas_thread_in_children


@dataclass(frozen=True)
class SweepConfig:
    """What the posture-map benchmark measures (defaults: the full suite).

    Attributes
    ----------
    angles_deg : tuple of float
        The grid values of theta_2 and of theta_3 (the map is their product).
    theory : str
    modes : int
    jobs : int
        Worker processes of the parallel pass (>= 2).
    chunks_per_job : int
        Chunks of the grid a worker, for load balance.
    rounds : int
        Interleaved serial / parallel rounds.
    """

    angles_deg: tuple[float, ...] = tuple(float(a) for a in range(-150, 151, 10))
    theory: str = "timoshenko"
    modes: int = 6
    jobs: int = 2
    chunks_per_job: int = 4
    rounds: int = 3


def grid(angles_deg: tuple[float, ...]) -> np.ndarray:
    """Every (theta_2, theta_3) of the map, shape (n^2, 2), deg; theta_3 varies fastest."""
    a = np.asarray(angles_deg, float)
    t2, t3 = np.meshgrid(a, a, indexing="ij")
    return np.column_stack([t2.ravel(), t3.ravel()])


def map_chunk(angles_deg: np.ndarray, theory: str, modes: int) -> np.ndarray:
    """The first ``modes`` frequencies (Hz) at each posture, shape (k, modes).

    Parameters
    ----------
    angles_deg : ndarray, shape (k, 2)
        (theta_2, theta_3) of each posture, deg.
    """
    import analytic

    return analytic.sweep(three_link(), np.asarray(angles_deg, float), theory=theory, modes=modes)


def _parallel_map(
    pool: ProcessPoolExecutor, postures: np.ndarray, config: SweepConfig
) -> np.ndarray:
    chunks = np.array_split(postures, config.jobs * config.chunks_per_job)
    parts = pool.map(map_chunk, chunks, [config.theory] * len(chunks), [config.modes] * len(chunks))
    return np.vstack(list(parts))


def measure(config: SweepConfig) -> dict[str, Any]:
    """Serial and parallel throughput of the posture map.

    Returns
    -------
    dict
        ``postures`` (count), ``grid_deg``, ``theory``, ``modes``, ``jobs``, ``pool_start_s``,
        ``serial`` and ``parallel`` (timings of a whole map as dicts, plus
        ``postures_per_s`` median / min / max), ``speed_up`` (serial over parallel, round by
        round), ``max_difference`` (largest relative difference of the two maps: they must
        agree to round-off) and ``frequencies_hz`` (the map, shape (n, n, modes), as lists).
    """
    if config.jobs < 2:
        raise ValueError(f"jobs must be >= 2 for a parallel pass; got {config.jobs}")
    postures = grid(config.angles_deg)
    n = len(postures)
    start = time.perf_counter()
    with one_blas_thread_in_children():
        pool = ProcessPoolExecutor(
            max_workers=config.jobs, mp_context=multiprocessing.get_context("spawn")
        )
        # Start every worker and load the solver in it while the variables say one thread.
        k = 2 * config.jobs
        list(pool.map(map_chunk, [postures[:1]] * k, [config.theory] * k, [1] * k))
    pool_start = time.perf_counter() - start
    try:
        map_chunk(postures[:1], config.theory, config.modes)  # warm-up in this process
        maps: dict[str, np.ndarray] = {}

        def serial() -> None:
            maps["serial"] = map_chunk(postures, config.theory, config.modes)

        def parallel() -> None:
            maps["parallel"] = _parallel_map(pool, postures, config)

        timings = paired({"serial": serial, "parallel": parallel}, rounds=config.rounds, warmup=0)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    difference = float(np.max(np.abs(maps["parallel"] / maps["serial"] - 1.0)))
    out: dict[str, Any] = {
        "postures": n,
        "grid_deg": list(config.angles_deg),
        "theory": config.theory,
        "modes": config.modes,
        "jobs": config.jobs,
        "pool_start_s": pool_start,
        "speed_up": ratio(timings["serial"], timings["parallel"]).to_dict(),
        "max_difference": difference,
        "frequencies_hz": maps["serial"].reshape(len(config.angles_deg), -1, config.modes).tolist(),
    }
    for key, timing in timings.items():
        out[key] = {
            **timing.to_dict(),
            "postures_per_s": {
                "median": n / timing.median_s,
                "min": n / timing.max_s,
                "max": n / timing.min_s,
            },
        }
    return out
