"""Many modes, none missed: the first 200 natural frequencies of a ten-link chain in a random
posture whose links range from L/h = 5 (past their Timoshenko cut-off within those 200) to
L/h = 500, and 200 modes of every case file through the command line.

The check needs no reference: J(omega), the Wittrick-Williams count, must be exactly k at the
midpoint between the k-th and (k+1)-th frequencies found; a missed, doubled or misordered root
breaks it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from analytic.dynamic_stiffness import natural_modes
from analytic.wittrick_williams import count
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case
from flexmodes.cli import main

CASES = sorted((Path(__file__).resolve().parents[2] / "cases").glob("*.toml"))
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")
MODES = 200


def ten_link_chain(seed: int = 2024) -> Manipulator:
    """Ten aluminium links, slenderness 5 to 500 in a random order, random lengths (the two
    thickest doubled, so that their cut-offs fall within 200 modes), bodies and postures."""
    rng = np.random.default_rng(seed)
    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
    slender = np.geomspace(5.0, 500.0, 10)
    rng.shuffle(slender)
    links = []
    for s in slender:
        length = float(rng.uniform(0.4, 1.0)) * (2.0 if s < 10 else 1.0)
        links.append(
            Link(
                length=length,
                material=alu,
                section=Rectangle(width=0.04, thickness=length / float(s)),
                tip_mass=float(rng.uniform(0.05, 1.0)),
                tip_inertia=float(rng.uniform(1e-5, 1e-3)),
            )
        )
    joints = [Joint()] + [Joint(angle_deg=float(rng.uniform(-150, 150))) for _ in range(9)]
    return Manipulator(name="ten-link chain", links=tuple(links), joints=tuple(joints))


def _assert_none_missing(manipulator: Manipulator, theory: str, omega: np.ndarray) -> None:
    assert omega.size == MODES
    assert np.all(np.diff(omega) >= 0.0)
    distinct = np.flatnonzero(np.diff(omega) > 0.0)
    mids = 0.5 * (omega[distinct] + omega[distinct + 1])
    np.testing.assert_array_equal(count(manipulator, theory, mids), distinct + 1)
    above = count(manipulator, theory, np.array([omega[-1] * (1 + 1e-9)]))
    assert above[0] >= MODES


@pytest.mark.parametrize("theory", THEORIES)
def test_two_hundred_modes_of_a_ten_link_chain(theory: str) -> None:
    chain = ten_link_chain()
    found = natural_modes(chain, theory=theory, modes=MODES)
    _assert_none_missing(chain, theory, found.omega)
    assert max(found.details["residual"]) < 1e-12
    if theory == "timoshenko":
        past = [link for link in chain.links if link.cutoff_omega < found.omega[-1]]
        assert len(past) >= 2
        assert min(link.slenderness for link in past) < 10


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_two_hundred_modes_of_every_case_from_the_command_line(
    path: Path, theory: str, capsys: pytest.CaptureFixture
) -> None:
    """Every case and theory: single links put many roots on (or within rounding of) a
    clamped-clamped member frequency, solved in bordered form, and their many short waves
    make the Rayleigh-Ritz estimates too large to be worth building."""
    args = ["solve", str(path), "--modes", str(MODES), "--theory", theory, "--json"]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["theory"] == theory
    omega = 2.0 * math.pi * np.array(doc["frequencies_hz"])
    _assert_none_missing(load_case(path), theory, omega)
