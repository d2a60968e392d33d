"""The exact solver's deferred import of scipy.linalg (analytic.linalg).

In a fresh interpreter (a subprocess), since what is imported is a property of the process.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_PROBE = textwrap.dedent(
    """
    import json, sys
    from threadpoolctl import ThreadpoolController
    import analytic
    from analytic import linalg

    before = linalg.blas_controller()
    loaded_early = "scipy.linalg" in sys.modules
    lapack = linalg.lapack()
    after = linalg.blas_controller()
    print(json.dumps({
        "loaded_early": loaded_early,
        "is_lapack": lapack is sys.modules["scipy.linalg.lapack"],
        "seconds": linalg.IMPORT_TIME.seconds,
        "again": linalg.lapack() is lapack,
        "seconds_again": linalg.IMPORT_TIME.seconds,
        "before": sorted(lib.filepath for lib in before.lib_controllers),
        "after": sorted(lib.filepath for lib in after.lib_controllers),
        "now": sorted(lib.filepath for lib in ThreadpoolController().lib_controllers),
    }))
    """
)


def test_scipy_is_imported_on_first_use_and_then_thread_limited() -> None:
    """``import analytic`` leaves scipy out; :func:`analytic.linalg.lapack` imports it once,
    records the time it took, and the BLAS controller made afterwards sees the libraries
    scipy brought (its own OpenBLAS in the wheels), so the one-thread limit covers them."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        check=True,
    )
    r = json.loads(out.stdout)
    assert not r["loaded_early"]
    assert r["is_lapack"] and r["again"]
    assert r["seconds"] > 0.0
    assert r["seconds_again"] == r["seconds"]  # the second call imports nothing
    assert r["after"] == r["now"]  # every BLAS loaded now, scipy's included
