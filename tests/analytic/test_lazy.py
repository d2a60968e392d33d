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


def _in_a_fresh_process(code: str) -> dict:
    """What ``code`` prints (one JSON document) when run by a new interpreter."""
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        check=True,
    )
    return json.loads(out.stdout)


def test_scipy_is_imported_on_first_use_and_then_thread_limited() -> None:
    """``import analytic`` leaves scipy out; :func:`analytic.linalg.lapack` imports it once,
    records the time it took, and the BLAS controller made afterwards sees the libraries
    scipy brought (its own OpenBLAS in the wheels), so the one-thread limit covers them."""
    r = _in_a_fresh_process(_PROBE)
    assert not r["loaded_early"]
    assert r["is_lapack"] and r["again"]
    assert r["seconds"] > 0.0
    assert r["seconds_again"] == r["seconds"]  # the second call imports nothing
    assert r["after"] == r["now"]  # every BLAS loaded now, scipy's included


_SOLVE_PROBE = textwrap.dedent(
    """
    import json, sys
    import analytic
    from analytic import linalg
    from flexmodes import load_case
    from validation.bundled import case_path

    arm = load_case(case_path("two_link_paper"))
    result = analytic.solve(arm, theory="timoshenko", modes=10)
    print(json.dumps({
        "source": linalg.dsytrf_source(),
        "ldl_used": linalg._numpy_dsytrf.cache_info().currsize == 1,
        "scipy_linalg": "scipy.linalg" in sys.modules,
        "scipy": "scipy" in sys.modules,
    }))
    """
)


def test_a_bundled_solve_takes_ldl_from_numpys_lapack_without_scipy() -> None:
    """The paper's two-link arm meets a member's pole in its first count, so its solve factors
    a bordered pivot by LDL^T; with numpy's wheels that comes from the OpenBLAS numpy bundles,
    and the process never imports scipy (about 160 ms of a 0.33 s ``flexmodes solve``)."""
    r = _in_a_fresh_process(_SOLVE_PROBE)
    assert r["source"] == "numpy"
    assert r["ldl_used"]
    assert not r["scipy_linalg"] and not r["scipy"]
