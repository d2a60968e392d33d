"""Regression tests against the exact solver on the arms that broke fem: links whose E I
differs by up to 1e10, pins anywhere (mechanisms), a very short link, very fine and very
coarse meshes.

Reference: the exact solver (dynamic stiffness with Wittrick-Williams counting, ~1e-12),
reached through the solver registry (fem itself never imports analytic). The arms are built in
tests/named_arms.py from the reports' descriptions. What the reports measured on the fem of
earlier releases is quoted in each docstring.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import named_arms
import numpy as np
import pytest

import fem
from flexmodes.cases import load_case
from flexmodes.errors import AccuracyWarning, SolverError
from flexmodes.model import Manipulator
from flexmodes.solvers import solve as dispatch

CASES = Path(__file__).resolve().parents[2] / "cases"

#: What fem promises at its default mesh.
PROMISED = fem.PROMISED_RTOL


def _exact(arm: Manipulator, theory: str, modes: int) -> np.ndarray:
    return dispatch(arm, solver="analytic", theory=theory, modes=modes).frequencies_hz


def _rel(f: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """|f / exact - 1|, and |f - exact| (which must be exactly 0) for a rigid-body mode."""
    ok = exact > 0
    return np.where(ok, np.abs(f / np.where(ok, exact, 1.0) - 1.0), np.abs(f - exact))


def _quiet_solve(arm: Manipulator, theory: str, modes: int, **kwargs):
    """fem.solve, failing on any AccuracyWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        return fem.solve(arm, theory=theory, modes=modes, **kwargs)


@pytest.mark.parametrize("theory", ["euler-bernoulli", "inextensible", "timoshenko"])
@pytest.mark.parametrize("ratio", [1e5, 1e8, 1e10])
def test_eccentric_mass_on_a_stiff_massless_arm(ratio, theory):
    """Earlier: f1 12 % high at E I ratio 1e8 (Euler-Bernoulli), +87 % inextensible; 1e-6 at
    1e5, 1.6e-4 at 1e6, 6e-3 at 1e7. Now the stiff arm's stiffness never meets the tube's."""
    arm = named_arms.eccentric_mass(ratio)
    res = _quiet_solve(arm, theory, 6)
    assert _rel(res.frequencies_hz, _exact(arm, theory, 6)).max() < PROMISED
    assert res.accuracy.met


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
@pytest.mark.parametrize("ratio", [1e6, 1e8, 1e10])
def test_steel_strip_with_a_body_on_a_stiff_light_arm(ratio, theory):
    """Earlier: the first 8 frequencies off by 6.9e-4 (E I ratio 1e6), 377 % (1e8) and 864 %
    (1e10), exit 0."""
    arm = named_arms.steel_strip(ratio)
    res = _quiet_solve(arm, theory, 8)
    assert _rel(res.frequencies_hz, _exact(arm, theory, 8)).max() < PROMISED


@pytest.mark.parametrize("theory", ["euler-bernoulli", "timoshenko"])
def test_three_thin_links_carrying_a_thick_one(theory):
    """h = 1 mm, 1 mm, 100 mm (E I ratio 1e6): earlier 7.2e-5 off (Euler-Bernoulli)."""
    arm = named_arms.three_thin_thick()
    res = _quiet_solve(arm, theory, 10)
    assert _rel(res.frequencies_hz, _exact(arm, theory, 10)).max() < PROMISED


@pytest.mark.parametrize("theory", ["euler-bernoulli", "timoshenko", "inextensible"])
def test_a_one_millimetre_link_in_a_chain(theory):
    """Earlier: 72 % off on mode 1 (Euler-Bernoulli). Its elements are 1e-3 / 2 m long, their
    stiffness ~1e15 times the others': in a block of its own."""
    arm = named_arms.short_link(1e-3)
    res = _quiet_solve(arm, theory, 10)
    assert _rel(res.frequencies_hz, _exact(arm, theory, 10)).max() < PROMISED


def _pinned(man: Manipulator, joints: tuple[int, ...]) -> Manipulator:
    for j in joints:
        man = man.with_joint_stiffness(j, 0.0)
    return man


@pytest.mark.parametrize(
    "joints", [(1,), (2,), (1, 2), (2, 3), (1, 2, 3)], ids=lambda j: "pins " + "-".join(map(str, j))
)
def test_mechanisms_have_one_rigid_mode_per_pin(joints):
    """Any number of pins, shoulder and elbows: exactly as many 0.0 Hz modes as pins (the
    mobility of the open chain), the elastic ones within 1e-6 of exact. Earlier: 73 of 400
    pinned-elbow arms failed ("expected 2 rigid-body modes ... omega^2 = 4.06e-06", or
    LinAlgError from eigh)."""
    base = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    arm = _pinned(base, joints)
    res = _quiet_solve(arm, "euler-bernoulli", 10)
    f = res.frequencies_hz
    r = len(joints)
    assert np.all(f[:r] == 0.0) and np.all(f[r:] > 0.0)
    assert _rel(f, _exact(arm, "euler-bernoulli", 10)).max() < PROMISED
    # the rigid-body modes are exact eigenvectors: no strain energy at all
    model = fem.assemble(arm, theory="euler-bernoulli", elements=8)
    sol = fem.eigen(model, modes=r + 1)
    assert np.all(model.energy_matrix(sol.vectors[:, :r]) == 0.0)
    assert np.all(sol.backward_errors[:r] == 0.0)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_a_pinned_arm_at_512_elements_a_link(theory):
    """Earlier: refused from 192 elements a link on, the rigid-body omega^2 coming out 4e-4."""
    arm = load_case(CASES / "two_link_paper.toml").with_joint_stiffness(1, 0.0)
    res = _quiet_solve(arm, theory, 10, elements=512)
    assert res.frequencies_hz[0] == 0.0
    assert _rel(res.frequencies_hz, _exact(arm, theory, 10)).max() < PROMISED


def test_one_element_a_link_says_where_it_cannot_represent_a_mode():
    """Earlier ``--elements 1`` printed a mode 7 of 3239.7 Hz where the exact one is 36.2 Hz,
    exit 0, silently: its estimated error (the error law at k h ~ 10) is beyond 1, and a
    warning names it as a mode the mesh cannot represent (an explicit mesh: returned, not
    refused; on the default mesh it would be refused)."""
    arm = load_case(CASES / "two_link_paper.toml")
    with pytest.warns(AccuracyWarning, match="cannot represent") as record:
        res = fem.solve(arm, theory="timoshenko", modes=10, elements=1)
    named = [w.message for w in record if "cannot represent" in str(w.message)]
    assert named and min(named[0].modes) <= 7
    assert not res.accuracy.met
    assert np.all(res.accuracy.frequency_error[np.array(named[0].modes) - 1] >= 1.0)


def test_an_explicit_mesh_too_coarse_for_the_modes_warns():
    """The estimates exceed 1e-6 from mode 5 on at 16 elements a link: a warning names the
    modes, the estimate and what to do; the result says the promise is not met."""
    arm = load_case(CASES / "three_link_industrial.toml")
    with pytest.warns(AccuracyWarning, match="more elements") as caught:
        res = fem.solve(arm, theory="timoshenko", modes=10, elements=16)
    exact = _exact(arm, "timoshenko", 10)
    error = _rel(res.frequencies_hz, exact)
    stated = res.accuracy.frequency_error
    assert not res.accuracy.met
    flagged = set(caught[0].message.modes)
    # every mode actually off by more than the promise is named, and its estimate covers it
    assert set(np.flatnonzero(error > PROMISED) + 1) <= flagged
    assert np.all(stated >= error / 3.0)
    assert str(caught[0].message) in res.accuracy.warnings


@pytest.mark.parametrize("elements", [10000, 20000])
def test_refinement_that_loses_accuracy_to_rounding_warns(elements):
    """The cubic Hermite element's stiffness has condition ~10 E^4 (E elements a link): from
    ~1e4 elements a link, machine precision times it exceeds 1 and refining loses more to
    rounding than it gains (earlier: 5.2e-7 at 10000 and 3.6e-4 at 50000, silently). Either
    the answer is within 1e-6 or fem says that rounding is the cause."""
    arm = load_case(CASES / "two_link_paper.toml")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        res = fem.solve(arm, theory="euler-bernoulli", modes=3, elements=elements)
    error = _rel(res.frequencies_hz, _exact(arm, "euler-bernoulli", 3))
    said = [w for w in caught if issubclass(w.category, AccuracyWarning)]
    if error.max() > PROMISED:
        assert said and "rounding" in str(said[0].message)
        assert np.all(res.accuracy.frequency_error >= error / 3.0)


def test_a_failed_factorisation_is_a_solver_error(monkeypatch):
    """numpy's LinAlgError never leaves fem.solve (it did from eigh): a stiffness that cannot
    be factorised is a SolverError (simulated here)."""
    import fem.spectrum as spectrum

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("2-th leading minor not positive definite")

    monkeypatch.setattr(spectrum.scipy.linalg, "cholesky_banded", broken)
    arm = load_case(CASES / "two_link_paper.toml")
    with pytest.raises(SolverError, match="factorisation"):
        fem.solve(arm, modes=3, elements=4)


def test_backward_errors_are_at_round_off_on_the_bundled_cases():
    for path in sorted(CASES.glob("*.toml")):
        res = fem.solve(load_case(path), theory="timoshenko", modes=10)
        assert np.all(res.accuracy.backward_error < 1e-14), path.stem
