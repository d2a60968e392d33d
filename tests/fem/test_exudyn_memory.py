"""exudyn's memory: linear in the model's size, and estimated before anything is allocated.

exudyn's own linearisation of a whole system is dense (several N x N arrays: 9.2 GB, then a
crash, for 200 links before); the model is now linearised in pieces and solved sparse.
:func:`fem.exudyn_model.memory_estimate` states the peak of a request; here it is checked
against the peak resident memory a fresh interpreter measures (its high-water mark VmHWM,
after a warm-up solve that loads what every solve loads), within FACTOR either way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from fem import exudyn_model as em
from flexmodes import Joint, Link, Manipulator, Material, Rectangle
from flexmodes.cases import load_case

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"
LONG = os.environ.get("FLEXMODES_FUZZ_PROFILE") == "long"

#: The estimate against the measured peak: measured 1.0 to 1.7 times it on requests of 10 to
#: 270 MB (chains of 10 to 200 links, 10 to 200 modes, 130 to 6000 elements).
FACTOR = 2.0


def chain(n: int, seed: int = 2024) -> Manipulator:
    """The ten-link chain of tests/analytic/test_many_modes.py, with ``n`` links: aluminium,
    slenderness 5 to 500 in a random order, random lengths, bodies and postures."""
    rng = np.random.default_rng(seed)
    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
    slender = np.geomspace(5.0, 500.0, n)
    rng.shuffle(slender)
    links = []
    for s in slender:
        length = float(rng.uniform(0.4, 1.0)) * (2.0 if s < 10 else 1.0)
        section = Rectangle(width=0.04, thickness=length / float(s))
        body = float(rng.uniform(0.05, 1.0)), float(rng.uniform(1e-5, 1e-3))
        links.append(
            Link(
                length=length, material=alu, section=section, tip_mass=body[0], tip_inertia=body[1]
            )
        )
    joints = [Joint()] + [Joint(angle_deg=float(rng.uniform(-150, 150))) for _ in range(n - 1)]
    return Manipulator(name=f"{n}-link chain", links=tuple(links), joints=tuple(joints))


_MEASURE = """
import json, sys, warnings
sys.path.insert(0, {tests!r})
warnings.simplefilter("ignore")
import numpy as np
from fem import exudyn_model as em
from flexmodes.cases import load_case
from test_exudyn_memory import chain

def high_water():
    # VmHWM: this program's peak resident memory (getrusage's ru_maxrss would start from the
    # parent's at the fork)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024

spec = json.loads({spec!r})
arm = chain(spec["links"]) if "links" in spec else load_case(spec["case"])
em.solve(load_case({warm!r}), theory=spec["theory"], modes=2, elements=4)
base = high_water()
result = em.solve(arm, theory=spec["theory"], modes=spec["modes"])
peak = high_water()
print(json.dumps({{"delta": peak - base, "base": base, "elements": result.details["elements"]}}))
"""


def _measured(spec: dict) -> dict:
    code = _MEASURE.format(
        tests=str(ROOT / "tests" / "fem"),
        spec=json.dumps(spec),
        warm=str(CASES / "cantilever_thick.toml"),
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=ROOT, env=env
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.parametrize(
    "spec",
    [
        pytest.param({"links": 60, "theory": "timoshenko", "modes": 10}, id="60 links"),
        pytest.param(
            {"case": str(CASES / "two_link_paper.toml"), "theory": "euler-bernoulli", "modes": 80},
            id="80 modes",
        ),
    ],
)
def test_the_estimate_is_within_a_factor_of_the_measured_peak(spec):
    arm = chain(spec["links"]) if "links" in spec else load_case(spec["case"])
    estimate = em.memory_estimate(arm, theory=spec["theory"], modes=spec["modes"])
    measured = _measured(spec)
    assert measured["delta"] > 10 * 2**20, measured  # large enough to mean something
    assert 1.0 / FACTOR <= estimate / measured["delta"] <= FACTOR, (estimate, measured)


def test_the_predicted_mesh_is_near_the_default_mesh():
    """The estimate predicts the default mesh without the pre-solve (measured within 20 %)."""
    arm = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    predicted = em.predicted_mesh(arm, theory="timoshenko", modes=30)
    mesh = em.default_mesh(arm, theory="timoshenko", modes=30).elements
    assert np.allclose(predicted, mesh, rtol=0.3)


@pytest.mark.parametrize("request_", [{"modes": 10**9}, {"modes": 10, "elements": 10**9}])
def test_huge_requests_are_estimated_at_once_and_refused_by_solve(request_):
    """The budget (flexmodes.solvers) asks before allocating: the estimate of a billion
    modes or elements is terabytes, and allocates next to nothing; solve itself refuses the
    impossible request (more modes than the model at MAX_ELEMENTS a link has) at once too."""
    arm = load_case(CASES / "three_link_industrial.toml")
    tracemalloc.start()
    need = em.memory_estimate(arm, theory="timoshenko", **request_)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert need > 10**12 and peak < 2**20
    if "elements" not in request_:
        with pytest.raises(ValueError, match=r"at most .*, the degrees of freedom"):
            em.solve(arm, theory="timoshenko", **request_)


@pytest.mark.skipif(not LONG, reason="run on demand: FLEXMODES_FUZZ_PROFILE=long (about 25 s)")
@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
def test_two_hundred_links_within_2_gb(theory):
    """200 links (9600 degrees of freedom): a dense linearisation needed 9.2 GB; the pieces
    peak at 0.19 GB (measured), as estimated."""
    spec = {"links": 200, "theory": theory, "modes": 10}
    measured = _measured(spec)
    assert measured["delta"] < 2e9
    estimate = em.memory_estimate(chain(200), theory=theory, modes=10)
    assert 1.0 / FACTOR <= estimate / measured["delta"] <= FACTOR
