"""Fixtures of the benchmark-suite tests.

``benchmarks/`` is run from the repository root (``python -m benchmarks``) and is not an
installed package, so the root is put on ``sys.path`` here. ``tiny_run`` runs every section of
the suite once on a tiny configuration and writes its report to a temporary folder; the
plumbing tests share it. Nothing here times anything for an assertion.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import (  # noqa: E402
    before_after,
    exact_costs,
    profiling,
    report,
    scaling,
    startup,
    suite,
    sweeps,
    work_precision,
)

#: Every section, each at its smallest useful size: one posture and theory, meshes on both
#: sides of the ratio targets (fem reaches 1e-6 near 21 elements a link, exudyn 1e-4 near 8),
#: two points a scaling curve, a 2 x 2 posture map on two processes, one before/after round
#: (profile and before_after).
TINY = suite.SuiteConfig(
    mode="test",
    work_precision=work_precision.WorkPrecisionConfig(
        postures=((45.0, 90.0),),
        theories=("euler-bernoulli",),
        rtols=(1e-8,),
        fem_elements=(4, 16, 32),
        exudyn_elements=(4, 16),
        budget_s=0.02,
        least=1,
        most=2,
        rounds=2,
    ),
    scaling=scaling.ScalingConfig(
        links=(1, 2),
        links_fit_from=1,
        modes=(10, 12),
        modes_fit_from=10,
        fem_dofs=(300.0, 600.0),
        fem_fit_from=300.0,
        budget_s=0.02,
        least=1,
        most=2,
    ),
    sweeps=sweeps.SweepConfig(angles_deg=(0.0, 90.0), rounds=1, chunks_per_job=1),
    profile=profiling.ProfileConfig(rounds=1, top=5, warmup_elements=4),
    # one solve, a short chain and a four-posture map, two runs each
    exact_costs=exact_costs.ExactCostsConfig(
        theories=("euler-bernoulli",), chain_modes=12, map_postures=4, repeats=2
    ),
    # one fresh process of the exact solver (plus the untimed one that compiles)
    startup=startup.StartupConfig(solvers=("analytic",), runs=1),
    # this tree only (no before tree), one round of tiny meshes, a two-point exponent
    before_after=before_after.BeforeAfterConfig(
        rounds=1,
        warmup=0,
        chunks=1,
        chunk_calls=2,
        fem_elements=4,
        exudyn_elements=4,
        exudyn_theories=("euler-bernoulli",),
        exponent_dofs=(300.0, 600.0),
        exponent_rounds=1,
        exponent_fit_from=300.0,
    ),
    # the dask section starts two clusters (about 10 s): its plumbing is tested apart, in
    # tests/benchmarks/test_dask_sweeps.py
    sections=tuple(s for s in suite.SECTIONS if s != "distributed"),
)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    """The results of the whole suite on :data:`TINY`, and the folder of its report."""
    results = suite.run(TINY, log=lambda line: None)
    out = report.write(results, tmp_path_factory.mktemp("bench") / "report")
    return results, out
