"""The exact solvers' memory: linear in the mode and link counts, and estimated before the solve.

Measured in a subprocess (the growth of its peak resident set over a warmed-up baseline, as
``resource.getrusage(RUSAGE_SELF).ru_maxrss`` reports it) and compared with
:func:`analytic.memory_estimate`, which must never be below the measured peak and not far
above it. (The larger requests of the issue, 500 to 2000 modes of the ten-link chain of
tests/analytic/test_many_modes.py and 200 links, take minutes; they are measured on demand,
with the same script, and reported in the closing note: 2000 modes of the ten-link chain peak
at about 0.1 GB above the baseline, where before the fix 1000 took 6.9 GB.)
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from arm_strategies import ten_link_chain

import analytic

#: The estimate may exceed the measured growth by this factor plus CHUNKS: it counts every
#: work chunk at its full budget (64 MiB for the counter and for the shapes, 128 MiB for the
#: paper method's matrices), which small requests do not fill.
FACTOR = 2.0
CHUNKS = 300 * 2**20

SCRIPT = textwrap.dedent(
    """
    import json, resource, sys, warnings
    sys.path[:0] = {paths!r}
    warnings.simplefilter("ignore")
    import numpy as np
    import analytic
    from arm_strategies import ten_link_chain
    from test_memory import chain_of
    analytic.solve(ten_link_chain(), modes=2, method={method!r})  # imports, caches
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    arm = ten_link_chain() if {links} == 10 else chain_of({links})
    analytic.solve(arm, theory={theory!r}, modes={modes}, method={method!r})
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({{"growth": (peak - base) * 1024}}))
    """
)


def chain_of(n: int):
    """An n-link aluminium chain: the ten-link chain's links repeated, its posture's angles
    repeated."""
    from dataclasses import replace

    base = ten_link_chain()
    links = tuple(base.links[i % 10] for i in range(n))
    joints = (base.joints[0], *(base.joints[1 + i % 9] for i in range(n - 1)))
    return replace(base, name=f"{n}-link chain", links=links, joints=joints)


def _measured(links: int, theory: str, modes: int, method: str) -> int:
    here = Path(__file__).resolve().parent
    code = SCRIPT.format(
        paths=[str(here), str(here.parent)],
        links=links,
        theory=theory,
        modes=modes,
        method=method,
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600
    )
    return int(json.loads(out.stdout.strip().splitlines()[-1])["growth"])


@pytest.mark.slow
@pytest.mark.parametrize(
    "links, theory, modes, method",
    [
        (10, "timoshenko", 400, "dynamic-stiffness"),
        (60, "euler-bernoulli", 20, "dynamic-stiffness"),
        (10, "inextensible", 60, "paper"),
        (40, "euler-bernoulli", 6, "paper"),
    ],
)
def test_the_estimate_bounds_the_measured_peak(links, theory, modes, method) -> None:
    arm = ten_link_chain() if links == 10 else chain_of(links)
    estimate = analytic.memory_estimate(arm, theory=theory, modes=modes, method=method)
    growth = _measured(links, theory, modes, method)
    assert growth <= estimate <= FACTOR * growth + CHUNKS, (growth / 2**20, estimate / 2**20)


@pytest.mark.parametrize("method", analytic.METHODS)
def test_the_estimate_grows_linearly_with_modes(method: str) -> None:
    """No term of the square of the mode count: doubling the modes (past the Rayleigh-Ritz
    estimates' range) at most doubles what grows. The issue's requests, 2000 modes of the
    ten-link chain and 10 modes of 200 links, fit in 2 GB. (In the link count both methods
    keep dense operators: the dynamic-stiffness posture operators, n x 6 x 3n, 40 MB at 200
    links; the paper method's characteristic matrices, 6n x 6n, 115 MB with their work
    copies at 200 links.)"""
    arm = ten_link_chain()

    def est(a, m):
        return analytic.memory_estimate(a, theory="timoshenko", modes=m, method=method)

    grow = [est(arm, m) - est(arm, 1) for m in (1000, 2000, 4000)]
    assert grow[1] <= 2.05 * grow[0] and grow[2] <= 2.05 * grow[1]
    assert est(arm, 2000) < 2 * 2**30
    assert est(chain_of(200), 10) < 2 * 2**30


def test_the_estimate_checks_its_arguments() -> None:
    arm = ten_link_chain()
    with pytest.raises(ValueError, match="modes"):
        analytic.memory_estimate(arm, theory="timoshenko", modes=0)
    with pytest.raises(ValueError, match="method"):
        analytic.memory_estimate(arm, theory="timoshenko", modes=3, method="fem")
