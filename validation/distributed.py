"""Sweep grids run chunk by chunk: on a dask.distributed cluster, or in this process.

:func:`run_grid` sends the chunks of a :class:`~validation.grid.SweepGrid` to a
``distributed.Client`` (the grid is scattered to every worker once; a task carries two
integers), gathers their frequencies into one array in grid order, and reports what went
wrong. :func:`open_client` gives that client: connected to a running scheduler by address
(``tcp://HOST:PORT``), or to a LocalCluster on this machine (loopback, one process of one
thread a worker). :func:`run_serial` runs the same chunks in this process.

Failures. A chunk whose task raises (an error of the solver, a lost worker that dask gave up
on, a result of the wrong shape) is submitted again, up to ``retries`` more times; each such
attempt is recorded (:attr:`GridResult.retried`). A chunk that fails every attempt is never
dropped in silence: its points are NaN in :attr:`GridResult.frequencies_hz`, it is listed in
:attr:`GridResult.failures`, and :attr:`GridResult.complete` is False. The caller decides
what an incomplete result is worth; ``flexmodes sweep`` writes it marked ``"complete":
false`` and exits with status 1 (see the README, "Distributed sweeps").

dask is imported only inside the functions that need it: the module imports without the
optional extra ``flexmodes[distributed]``.
"""

from __future__ import annotations

import logging
import signal
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from validation.grid import (
    Chunk,
    SweepGrid,
    chunks,
    default_chunk_size,
    evaluate_chunk,
    posture_batch,
)

#: Attempts after the first of a chunk that failed.
DEFAULT_RETRIES = 2

#: Seconds to wait for a scheduler given by address before giving up.
CONNECT_TIMEOUT_S = 10.0

#: The chunk function: ``evaluate(grid, chunk)`` -> frequencies, shape (chunk.size, modes).
Evaluate = Callable[[SweepGrid, Chunk], np.ndarray]


class DistributedUnavailable(ImportError):
    """dask.distributed is not installed (the optional extra ``flexmodes[distributed]``)."""


@dataclass(frozen=True)
class ChunkFailure:
    """A failed attempt at a chunk (:attr:`GridResult.retried`) or a chunk given up on
    (:attr:`GridResult.failures`).

    Attributes
    ----------
    chunk : Chunk
    attempts : int
        Attempts made at the chunk when this was recorded (1 for a first failure).
    error : str
        The last error: its type and message, one line.
    """

    chunk: Chunk
    attempts: int
    error: str

    def describe(self) -> str:
        """One line: the chunk, how often it failed, and the error."""
        times = "once" if self.attempts == 1 else f"{self.attempts} times"
        return f"{self.chunk.describe()} failed {times}: {self.error}"


@dataclass(frozen=True)
class GridResult:
    """The frequencies of a grid, gathered in grid order, and what went wrong.

    Attributes
    ----------
    grid : SweepGrid
    frequencies_hz : ndarray, shape (grid.points, grid.modes)
        Hz, point by point in C order; NaN at the points of :attr:`failures`.
    chunk_size : int
        Points of the largest chunk (a chunk is a whole number of the batches of
        :func:`analytic.sweep`: :func:`validation.grid.chunks`).
    chunks : int
        Number of chunks.
    workers : int
        Worker threads that ran them (1 for :func:`run_serial`).
    retried : tuple of ChunkFailure
        Every failed attempt, of chunks that succeeded later and of those given up on.
    failures : tuple of ChunkFailure
        Chunks that failed all their attempts (their last error).
    elapsed_s : float
        Wall time of the run, s (without starting the cluster).
    """

    grid: SweepGrid
    frequencies_hz: np.ndarray
    chunk_size: int
    chunks: int
    workers: int
    retried: tuple[ChunkFailure, ...]
    failures: tuple[ChunkFailure, ...]
    elapsed_s: float

    @property
    def complete(self) -> bool:
        """True when every chunk delivered."""
        return not self.failures

    @property
    def missing_points(self) -> int:
        """Points of the failed chunks."""
        return sum(f.chunk.size for f in self.failures)

    def values(self) -> np.ndarray:
        """:attr:`frequencies_hz` shaped as the grid, shape (*grid.shape, grid.modes)."""
        return self.frequencies_hz.reshape(*self.grid.shape, self.grid.modes)


def _error_text(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _checked(grid: SweepGrid, chunk: Chunk, value: Any) -> np.ndarray:
    """The chunk's result, or ValueError when it has not the shape of the chunk."""
    a = np.asarray(value, dtype=float)
    if a.shape != (chunk.size, grid.modes):
        raise ValueError(
            f"the chunk function returned shape {a.shape}; expected {(chunk.size, grid.modes)}"
        )
    return a


def _chunk_size(grid: SweepGrid, chunk_size: int | None, workers: int) -> int:
    if chunk_size is None:
        return default_chunk_size(grid.points, workers)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1; got {chunk_size!r}")
    return chunk_size


def _require_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise DistributedUnavailable(
            "dask.distributed is not installed; install the extra: "
            "pip install 'flexmodes[distributed]'"
        ) from exc
    return distributed


def run_grid(
    grid: SweepGrid,
    *,
    client: Any,
    chunk_size: int | None = None,
    retries: int = DEFAULT_RETRIES,
    progress: Callable[[int], None] | None = None,
    evaluate: Evaluate = evaluate_chunk,
) -> GridResult:
    """Compute ``grid`` on the workers of ``client``, chunk by chunk.

    Parameters
    ----------
    grid : SweepGrid
    client : distributed.Client
    chunk_size : int, optional
        Points a chunk; default :func:`~validation.grid.default_chunk_size` for the
        client's worker threads.
    retries : int
        Attempts after the first of a chunk that failed, >= 0.
    progress : callable, optional
        ``progress(n)`` is called with the points of each chunk as it completes.
    evaluate : callable
        ``evaluate(grid, chunk)``, default :func:`~validation.grid.evaluate_chunk`; it must be
        importable or picklable by the workers.

    Returns
    -------
    GridResult
        Complete, or with the chunks that failed every attempt (see the module docstring).
    """
    distributed = _require_distributed()
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0; got {retries!r}")
    workers = worker_threads(client)
    size = _chunk_size(grid, chunk_size, workers)
    todo = chunks(grid, size, batch=posture_batch())
    start = time.perf_counter()
    out = np.full((grid.points, grid.modes), np.nan)
    # one name per run, so that runs sharing a scheduler never share (or cache) tasks
    run = uuid.uuid4().hex[:12]
    remote_grid = client.scatter(grid, broadcast=True, hash=False)

    def submit(chunk: Chunk, attempt: int):
        return client.submit(
            evaluate,
            remote_grid,
            chunk,
            key=f"flexmodes-chunk-{run}-{chunk.index}-{attempt}",
            pure=False,
            retries=0,
        )

    pending = {}
    for c in todo:
        pending[submit(c, 0)] = (c, 0)
    retried: list[ChunkFailure] = []
    failures: list[ChunkFailure] = []
    queue = distributed.as_completed(list(pending))
    try:
        for future in queue:
            chunk, attempt = pending.pop(future)
            try:
                out[chunk.start : chunk.stop] = _checked(grid, chunk, future.result())
            except Exception as exc:  # any failure of a task is the chunk's, recorded
                record = ChunkFailure(chunk, attempt + 1, _error_text(exc))
                retried.append(record)
                if attempt < retries:
                    again = submit(chunk, attempt + 1)
                    pending[again] = (chunk, attempt + 1)
                    queue.add(again)
                else:
                    failures.append(record)
                    out[chunk.start : chunk.stop] = np.nan
                    if progress is not None:
                        progress(chunk.size)
            else:
                if progress is not None:
                    progress(chunk.size)
            finally:
                future.release()
    except BaseException:
        client.cancel(list(pending), force=True)
        raise
    finally:
        client.cancel([remote_grid], force=True)
    return GridResult(
        grid=grid,
        frequencies_hz=out,
        chunk_size=max(c.size for c in todo),
        chunks=len(todo),
        workers=workers,
        retried=tuple(retried),
        failures=tuple(sorted(failures, key=lambda f: f.chunk.index)),
        elapsed_s=time.perf_counter() - start,
    )


def run_serial(
    grid: SweepGrid,
    *,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    evaluate: Evaluate = evaluate_chunk,
) -> GridResult:
    """Compute ``grid`` in this process, chunk by chunk (the chunks only pace ``progress``).

    An error of a chunk is raised as it is (a retry in the same process would repeat it).
    """
    size = _chunk_size(grid, chunk_size, 1)
    todo = chunks(grid, size, batch=posture_batch())
    start = time.perf_counter()
    out = np.empty((grid.points, grid.modes))
    for chunk in todo:
        out[chunk.start : chunk.stop] = _checked(grid, chunk, evaluate(grid, chunk))
        if progress is not None:
            progress(chunk.size)
    return GridResult(
        grid=grid,
        frequencies_hz=out,
        chunk_size=max(c.size for c in todo),
        chunks=len(todo),
        workers=1,
        retried=(),
        failures=(),
        elapsed_s=time.perf_counter() - start,
    )


@contextmanager
def open_client(*, scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: of the scheduler at ``scheduler``, else of a LocalCluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler, e.g. ``tcp://10.0.0.5:8786``; its workers are the
        cluster's own.
    workers : int, optional
        Worker processes of the LocalCluster (>= 1; default: the cores this process may use),
        each with one thread, on the loopback interface (the scheduler's HTTP endpoint on a
        free port). Not with ``scheduler``.

    Yields
    ------
    distributed.Client
        Closed on leaving (the LocalCluster with it).

    Raises
    ------
    DistributedUnavailable
        Without the optional extra.
    OSError
        When the scheduler cannot be reached within :data:`CONNECT_TIMEOUT_S`.
    """
    distributed = _require_distributed()
    if scheduler is not None and workers is not None:
        raise ValueError("workers is for a LocalCluster; a scheduler's workers are its own")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise ValueError(f"workers must be an integer >= 1; got {workers!r}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be an integer >= 1; got {workers!r}")
    if scheduler is not None:
        client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    from validation.command import default_jobs

    # dask's workers start with MALLOC_TRIM_THRESHOLD_=65536, which returns freed memory to
    # the system at once: the solver's many small temporaries then cost twice the time
    # (0.55 s against 1.0-1.2 s for 128 postures, measured in one process with and without
    # it); None leaves glibc's own threshold
    no_trim = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
    with dask.config.set(no_trim):
        cluster = _local_cluster(distributed, workers or default_jobs())
    try:
        client = distributed.Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _local_cluster(distributed: Any, workers: int) -> Any:
    return distributed.LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        # each worker process runs dask_setup below: Ctrl-C is for this process alone
        preload=["validation.distributed"],
        host="127.0.0.1",
        # any free loopback port: the scheduler always serves HTTP (8787 may be taken)
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.ERROR,
    )


def dask_setup(worker: Any) -> None:
    """Preload of the LocalCluster's worker processes: ignore SIGINT.

    Ctrl-C reaches every process of the terminal's process group; the command handles it
    (cancels the tasks, closes the cluster, exits 130) and the workers, ended with the
    cluster, would otherwise each print a KeyboardInterrupt traceback.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_threads(client: Any) -> int:
    """Worker threads of ``client``'s cluster."""
    return max(1, sum(client.nthreads().values()))


__all__ = [
    "CONNECT_TIMEOUT_S",
    "DEFAULT_RETRIES",
    "ChunkFailure",
    "DistributedUnavailable",
    "GridResult",
    "open_client",
    "run_grid",
    "run_serial",
    "worker_threads",
]
