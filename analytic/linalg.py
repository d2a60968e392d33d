"""Modules the exact solver imports on first use, and the wall time spent importing them.

``scipy.linalg`` (for LAPACK's Bunch-Kaufman ``dsytrf``) is needed only at trial frequencies
close to a member's pole, which most solves of small arms never meet (the bundled two- and
three-link arms at 10 modes: none), while importing it costs more than numpy's own import:
about half the CPU time of a whole ``flexmodes solve`` of the two-link arm (0.55 s before,
0.28 s without it; benchmarks/startup.py). It is imported by :func:`lapack` on first use,
and :data:`IMPORT_TIME` lets a solve's clock leave that time out, so that ``elapsed_s``
measures the solve only (docs/CASE_FORMAT.md).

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

from flexmodes.blas import controller as blas_controller

__all__ = ["IMPORT_TIME", "blas_controller", "lapack", "scipy_loaded"]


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
