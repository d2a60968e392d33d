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
from arm_strategies import ten_link_chain

from analytic.dynamic_stiffness import natural_modes
from analytic.dynamic_stiffness.bordered import count
from flexmodes import Manipulator, load_case
from flexmodes.cli import main

CASES = sorted((Path(__file__).resolve().parents[2] / "cases").glob("*.toml"))
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")
MODES = 200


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
