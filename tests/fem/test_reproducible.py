"""fem's and exudyn's solves are reproducible and leave the caller's random numbers alone.

The 1-norm estimates (K_ee's condition, M's norm where it is not assembled, exudyn's M_z norm)
use fem.spectrum.onenorm_estimate, which draws nothing: scipy's ``onenormest`` with two
vectors draws its second from NumPy's global random state, so that the ``condition`` detail
and the backward errors changed from run to run and a solve moved the caller's random stream.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import fem
import fem.assembly as assembly
import fem.spectrum as spectrum
from fem import exudyn_model
from flexmodes.cases import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"

#: Hager's and Higham's estimate is within a factor 3 of ||A||_1 in practice (Higham,
#: Accuracy and Stability of Numerical Algorithms, 2nd ed., Section 15.3); on the seeded
#: symmetric matrices below it was measured within 2.04 of it, 78 of the 120 exactly.
ESTIMATE_FACTOR = 3.0


@pytest.fixture(scope="module")
def arms():
    arm = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    # rigid joints (M's norm assembled from R W) and a pin with a spring (M's norm estimated)
    return {"rigid": arm, "pinned": arm.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)}


def _fresh(monkeypatch):
    """No posture-free part nor what is derived from it kept: every solve estimates afresh."""
    monkeypatch.setattr(assembly, "PATTERN_CACHE_MAX", -1)


@pytest.mark.parametrize("kind", ["rigid", "pinned"])
@pytest.mark.parametrize("solver", ["fem", "exudyn"])
def test_two_solves_give_identical_details_and_leave_global_random_state(
    arms, kind, solver, monkeypatch
):
    _fresh(monkeypatch)
    solve = fem.solve if solver == "fem" else exudyn_model.solve
    # the legacy global state is what scipy's onenormest draws from, hence what is checked
    np.random.seed(1234)  # noqa: NPY002
    before = np.random.get_state()  # noqa: NPY002
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = solve(arms[kind], theory="timoshenko", modes=8, elements=10)
        second = solve(arms[kind], theory="timoshenko", modes=8, elements=10)
    after = np.random.get_state()  # noqa: NPY002
    assert before[0] == after[0] and np.array_equal(before[1], after[1])
    assert before[2:] == after[2:]
    assert np.array_equal(first.accuracy.backward_error, second.accuracy.backward_error)
    if solver == "fem":
        assert first.details["condition"] == second.details["condition"]
        assert np.isfinite(first.details["condition"])


def test_condition_estimate_is_the_same_afresh_and_near_the_exact_one(arms):
    model = fem.assemble(arms["pinned"], theory="timoshenko", elements=6)
    part = spectrum._partition(model)
    factor = spectrum.ScaledCholesky.of(part.k_ee)
    n = len(factor.scale)
    # the exact ||(D A D)^-1||_1 from the explicit inverse, times ||D A D||_1
    inverse = np.linalg.inv(np.diag(factor.scale) @ part.k_ee.toarray() @ np.diag(factor.scale))
    exact = factor.norm * np.abs(inverse).sum(axis=0).max()
    estimate = factor.condition()
    assert estimate == spectrum.ScaledCholesky.of(part.k_ee).condition()
    assert exact / ESTIMATE_FACTOR <= estimate <= exact * (1.0 + 1e-12)
    assert n > 4  # the estimator, not the small models' exact branch


def test_onenorm_estimate_is_a_close_lower_bound():
    rng = np.random.default_rng(7)
    worst = 1.0
    for n in (1, 3, 4, 5, 12, 60):
        for _ in range(20):
            a = rng.standard_normal((n, n))
            a = a + a.T
            exact = np.abs(a).sum(axis=0).max()
            estimate = spectrum.onenorm_estimate(lambda x, a=a: a @ x, n)
            assert estimate <= exact * (1.0 + 1e-12)
            assert estimate >= exact / ESTIMATE_FACTOR
            worst = max(worst, exact / estimate)
            if n <= 4:
                assert estimate == exact
    assert worst > 1.0  # the random matrices do exercise the estimate
