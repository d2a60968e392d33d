"""LAPACK for the exact solver without importing scipy.linalg where numpy's own will do.

The link-by-link factorisation takes the inertia of a pivot kept in bordered form (at trial
frequencies at or close to a member's pole, which the root search visits routinely: every
bundled case meets one in its first count) from LAPACK's Bunch-Kaufman ``dsytrf``. Importing
``scipy.linalg`` for it costs about 160 ms on the 2-core reference machine, more than numpy's
own import and more than a small solve (benchmarks/startup.py measures the whole
``flexmodes solve``). numpy's wheels carry a full OpenBLAS with LAPACK (the ILP64 build of the
scipy-openblas project, symbols ``scipy_<name>64_``), loaded with ``numpy.linalg``; where it is
there, :func:`ldl_inertia` calls its ``dsytrf`` through ctypes, found by threadpoolctl among the
loaded libraries, with the arguments scipy's wrapper passes (the same unblocked code path).
The two give the same factors bit for bit (tests/analytic/test_lazy.py). Elsewhere (a numpy
built on another LAPACK) scipy's wrapper serves.

``scipy.linalg.lapack`` itself (the paper method's banded LU, and that fallback) is imported by
:func:`lapack` on first use, and :data:`IMPORT_TIME` lets a solve's clock leave that time out,
so that ``elapsed_s`` measures the solve only (docs/CASE_FORMAT.md). In the one call that
imports it, scipy's own OpenBLAS is not under the one-thread limit that call entered before it
was loaded (every later call is). Measured on the 2-core machine, two BLAS threads left
``dsytrf`` as fast up to 60 rows (10 links) and made it 5 to 7 times slower at 120 rows (20
links): only a first call on a long chain pays it, once.
"""

from __future__ import annotations

import ctypes
import functools
import sys
import threading
import time
from collections.abc import Callable
from types import ModuleType

import numpy as np

from flexmodes.blas import controller as blas_controller

__all__ = [
    "IMPORT_TIME",
    "blas_controller",
    "dsytrf_source",
    "lapack",
    "ldl_inertia",
    "scipy_loaded",
]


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


#: The symbol of ``dsytrf`` in the OpenBLAS of numpy's wheels (ILP64: 64-bit integers).
_NUMPY_DSYTRF = "scipy_dsytrf_64_"


@functools.cache
def _numpy_dsytrf() -> Callable[..., None] | None:
    """``dsytrf`` of the OpenBLAS that numpy loaded, as a ctypes function, or None."""
    for lib in blas_controller().lib_controllers:
        if lib.internal_api != "openblas":
            continue
        try:
            function = lib.dynlib[_NUMPY_DSYTRF]
        except AttributeError:
            continue
        # uplo, n, a, lda, ipiv, work, lwork, info (pointers), and the hidden length of uplo
        function.argtypes = [ctypes.c_char_p] + [ctypes.c_void_p] * 7 + [ctypes.c_size_t]
        function.restype = None
        return function
    return None


def dsytrf_source() -> str:
    """Which LAPACK :func:`ldl_inertia` calls.

    Returns
    -------
    str
        ``"numpy"``: the OpenBLAS numpy's wheels bundle, through ctypes (no scipy import);
        ``"scipy"``: ``scipy.linalg.lapack``, imported on first use.

    Examples
    --------
    >>> from analytic.linalg import dsytrf_source, ldl_inertia
    >>> dsytrf_source() in ("numpy", "scipy")
    True
    >>> neg, logabs = ldl_inertia(np.array([[[0.0, 2.0], [2.0, 0.0]]]))  # eigenvalues -2, 2
    >>> int(neg[0]), round(float(np.exp(logabs[0])), 12)
    (1, 4.0)
    """
    return "numpy" if _numpy_dsytrf() is not None else "scipy"


def _dsytrf_batch(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LAPACK ``dsytrf`` (lower) of each symmetric matrix of ``a`` (m, k, k): the factors
    (m, k, k; the lower triangle in LAPACK's column-major order, that is the upper one of
    each C-ordered matrix) and the pivots (m, k), 1-based as LAPACK gives them."""
    m, size = a.shape[0], a.shape[-1]
    function = _numpy_dsytrf()
    if function is None:
        lapack_module = lapack()  # scipy.linalg, imported on first use
        factors = np.empty((m, size, size))
        piv = np.empty((m, size), dtype=int)
        for i in range(m):
            # a C-ordered symmetric matrix is its own Fortran transpose
            ldu, ipiv, info = lapack_module.dsytrf(a[i], lower=1)
            if info < 0:  # pragma: no cover - an argument error inside LAPACK
                raise RuntimeError(f"dsytrf rejected argument {-info}")
            factors[i] = ldu
            piv[i] = ipiv
        return factors, piv
    # LAPACK reads column-major: the C-ordered transposes are the matrices themselves, so that
    # the lower triangle read is each matrix's own (as scipy's wrapper passes it, which matters
    # where rounding left a matrix a few ulps from symmetric)
    factors = np.ascontiguousarray(np.swapaxes(np.asarray(a, dtype=np.float64), 1, 2))
    piv = np.empty((m, size), dtype=np.int64)
    # n (= lda), lwork = n (scipy's default: LAPACK's unblocked dsytf2 at every size), info
    ints = np.array([size, max(size, 1), 0], dtype=np.int64)
    work = np.empty(max(size, 1))
    n_ptr = ints.ctypes.data
    a_ptr, piv_ptr, work_ptr = factors.ctypes.data, piv.ctypes.data, work.ctypes.data
    a_step, piv_step = 8 * size * size, 8 * size
    for i in range(m):
        function(
            b"L",
            n_ptr,
            a_ptr + i * a_step,
            n_ptr,
            piv_ptr + i * piv_step,
            work_ptr,
            n_ptr + 8,
            n_ptr + 16,
            1,
        )
        if ints[2] < 0:  # pragma: no cover - an argument error inside LAPACK
            raise RuntimeError(f"dsytrf rejected argument {-ints[2]}")
    # back in the layout scipy's wrapper returns
    return np.swapaxes(factors, 1, 2), piv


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
    factors, piv = _dsytrf_batch(a)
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
