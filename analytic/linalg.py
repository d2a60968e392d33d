"""Modules the exact solver imports on first use, and the wall time spent importing them.

``scipy.linalg`` (for LAPACK's Bunch-Kaufman ``dsytrf``) is needed only at trial frequencies
at or close to a member's pole, where the link-by-link factorisation keeps the member's block
in bordered form. The root search visits such frequencies routinely (every bundled case
meets one in its first count), and importing scipy.linalg costs about 185 ms on the 2-core
reference machine, more than numpy's own import (benchmarks/startup.py measures the whole
``flexmodes solve``). It is imported by :func:`lapack` on first use, so a process that never
meets a pole does not pay it, and :data:`IMPORT_TIME` lets a solve's clock leave that time
out, so that ``elapsed_s`` measures the solve only (docs/CASE_FORMAT.md).

In the one call that imports it, scipy's own OpenBLAS is not under the one-thread limit that
call entered before it was loaded (every later call is). Measured on the 2-core machine,
two BLAS threads left ``dsytrf`` as fast up to 60 rows (10 links) and made it 5 to 7 times
slower at 120 rows (20 links): only a first call on a long chain pays it, once.
"""

from __future__ import annotations

import sys
import threading
import time
from types import ModuleType

import numpy as np

from flexmodes.blas import controller as blas_controller

__all__ = ["IMPORT_TIME", "blas_controller", "lapack", "ldl_inertia", "scipy_loaded"]


class _ImportTime:
    """Wall seconds this process spent in the deferred imports of :func:`lapack` (each
    module is imported once a process, so this grows at most once)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.lock = threading.Lock()


#: The running total; a solve subtracts its growth during the solve from its elapsed time.
IMPORT_TIME = _ImportTime()


def lapack() -> ModuleType:
    """``scipy.linalg.lapack``, imported on the first call (its import time is recorded)."""
    module = sys.modules.get("scipy.linalg.lapack")
    if module is not None:
        return module
    with IMPORT_TIME.lock:
        start = time.perf_counter()
        from scipy.linalg import lapack as module

        blas_controller()  # the one that sees scipy's OpenBLAS: part of the import's cost
        IMPORT_TIME.seconds += time.perf_counter() - start
    return module


def scipy_loaded() -> bool:
    """Whether ``scipy.linalg`` (and with it scipy's own OpenBLAS) is loaded in this process."""
    return "scipy.linalg" in sys.modules


def ldl_inertia(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Negative eigenvalue count and log |det| of each symmetric matrix, from LDL^T.

    Formulation: docs/FORMULATION.md (W.5).

    LAPACK ``dsytrf`` (Bunch-Kaufman diagonal pivoting, backward stable) factors
    P A P^T = L D L^T with D block diagonal (1x1 and 2x2 blocks); by Sylvester's law of inertia
    A and D have the same number of negative eigenvalues, and det A = det D. A 2x2 block
    [[a, b], [b, c]] has one negative eigenvalue if a c - b^2 < 0, else two if a + c < 0, else
    none. An exactly zero pivot (a singular matrix) counts as non-negative.
    """
    a = np.asarray(matrices, dtype=float)
    m, size = a.shape[0], a.shape[-1]
    if size == 0:
        return np.zeros(m, dtype=int), np.zeros(m)
    lapack_module = lapack()  # scipy.linalg, imported on first use (analytic.linalg)
    factors = np.empty((m, size, size))
    piv = np.empty((m, size), dtype=int)
    for i in range(m):
        # a C-ordered symmetric matrix is its own Fortran transpose
        ldu, ipiv, info = lapack_module.dsytrf(a[i], lower=1)
        if info < 0:  # pragma: no cover - an argument error inside LAPACK
            raise RuntimeError(f"dsytrf rejected argument {-info}")
        factors[i] = ldu
        piv[i] = ipiv
    rows = np.arange(size)
    diag = factors[:, rows, rows]
    sub = np.zeros((m, size))
    sub[:, :-1] = factors[:, rows[1:], rows[:-1]]
    two = piv < 0
    # position within a run of 2x2-block markers: blocks pair up from the start of a run (two
    # adjacent 2x2 blocks make a run of four)
    pos = np.broadcast_to(rows, (m, size))
    last_single = np.maximum.accumulate(np.where(two, -1, pos), axis=1)
    first = two & ((pos - last_single - 1) % 2 == 0)
    single = ~two
    a22 = np.concatenate([diag[:, 1:], np.zeros((m, 1))], axis=1)
    det2 = diag * a22 - sub**2
    in_block = np.where(det2 < 0, 1, np.where(diag + a22 < 0, 2, 0))
    neg = np.count_nonzero(single & (diag < 0), axis=1) + np.where(first, in_block, 0).sum(1)
    with np.errstate(divide="ignore"):
        logs = np.where(single, np.log(np.abs(diag)), 0.0)
        logs += np.where(first, np.log(np.abs(det2)), 0.0)
    return neg, logs.sum(axis=1)
