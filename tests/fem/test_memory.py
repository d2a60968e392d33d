"""fem.memory_estimate against the peak that tracemalloc measures (numpy's and scipy's arrays,
where all of fem's memory lives), on requests that take each path of the solver: the dense
eigen solve, ARPACK on a fine explicit mesh, a pinned arm."""

from __future__ import annotations

import tracemalloc
import warnings
from pathlib import Path

import pytest

import fem
from fem.modal import MEMORY_FACTOR
from flexmodes.cases import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"


def _peak(arm, **request) -> int:
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fem.solve(arm, **request)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


#: One request a path: the dense solve (default mesh), ARPACK on a fine explicit mesh, a
#: mechanism (pins deflated). Measured peak / estimate 0.5 to 0.7 on these, on 40 modes of the
#: three-link arm (0.60) and on 200 of the inextensible one (0.81); those two
#: requests are left out for their time (10 s and more under tracemalloc).
REQUESTS = [
    ("two_link_paper", "euler-bernoulli", 10, None),
    ("two_link_paper", "timoshenko", 10, 1000),
    ("three_link_pinned", "euler-bernoulli", 20, 200),
]


@pytest.mark.parametrize(("case", "theory", "modes", "elements"), REQUESTS)
def test_the_estimate_is_within_its_factor_of_the_measured_peak(case, theory, modes, elements):
    if case == "three_link_pinned":
        arm = (
            load_case(CASES / "three_link_industrial.toml")
            .with_joint_stiffness(1, 0.0)
            .with_joint_stiffness(2, 0.0)
        )
    else:
        arm = load_case(CASES / f"{case}.toml")
    estimate = fem.memory_estimate(arm, theory=theory, modes=modes, elements=elements)
    peak = _peak(arm, theory=theory, modes=modes, elements=elements)
    assert 1 / MEMORY_FACTOR <= peak / estimate <= MEMORY_FACTOR, (peak, estimate)


def test_a_billion_elements_are_estimated_without_allocating():
    arm = load_case(CASES / "two_link_paper.toml")
    tracemalloc.start()
    try:
        estimate = fem.memory_estimate(arm, theory="timoshenko", modes=10, elements=10**9)
        used = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert estimate > 10**11  # hundreds of GB: refused by any budget
    assert used < 10**6


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_modes_are_refused(bad):
    arm = load_case(CASES / "two_link_paper.toml")
    with pytest.raises(ValueError, match="modes"):
        fem.memory_estimate(arm, theory="timoshenko", modes=bad)
