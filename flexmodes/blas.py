"""One BLAS thread: the one limit used by the solvers' callers, the report pool and benchmarks.

The solvers factor many small matrices (6 n x 6 n for the exact solver, banded ones for the
finite elements); a multithreaded BLAS gains nothing on them, and when the cores are shared (a
process pool, other jobs) its spinning threads slowed them down by factors of 10 to 1000 in
measurements on a 2-core machine. Two ways to limit it, for two situations:

- :func:`one_blas_thread` limits the BLAS already loaded in *this* process (threadpoolctl);
- :func:`one_blas_thread_in_children` sets the environment variables that a process started
  afterwards (spawned) reads before its numpy loads the BLAS.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager

from threadpoolctl import ThreadpoolController

#: The environment variables that set the BLAS thread count of a process at its start-up.
BLAS_THREAD_VARIABLES: tuple[str, ...] = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
)


def controller() -> ThreadpoolController:
    """A controller of the BLAS libraries loaded now.

    Making one scans the loaded libraries (about 10 ms), so it is made once a process, and
    once more after ``scipy.linalg`` is imported: scipy brings its own OpenBLAS, which a limit
    reaches only through a controller made after it was loaded.
    """
    return _controller("scipy.linalg" in sys.modules)


@functools.cache
def _controller(with_scipy: bool) -> ThreadpoolController:
    return ThreadpoolController()


def blas_threads(limit: int = 1) -> AbstractContextManager[object]:
    """A context within which the BLAS of this process runs on at most ``limit`` threads.

    Parameters
    ----------
    limit : int
        Threads, >= 1.

    Examples
    --------
    >>> import numpy as np
    >>> with blas_threads(1):
    ...     float(np.linalg.det(np.eye(3)))
    1.0
    """
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ValueError(f"limit must be an integer >= 1; got {limit!r}")
    return controller().limit(limits=limit, user_api="blas")


def one_blas_thread() -> AbstractContextManager[object]:
    """A context within which the BLAS of this process runs on one thread."""
    return blas_threads(1)


@contextmanager
def one_blas_thread_in_children() -> Iterator[None]:
    """Within: processes started (spawned) get one BLAS thread each.

    Each worker of a pool already has a core of its own; BLAS threads on top would
    oversubscribe the cores. Spawned workers read :data:`BLAS_THREAD_VARIABLES` at start-up,
    before numpy loads its BLAS; the environment is restored on exit.
    """
    saved = {n: os.environ.get(n) for n in BLAS_THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v
