"""exudyn on the arms that used to defeat it, and its statement of accuracy.

The reference is the exact solver (``flexmodes.solvers.solve(..., solver="analytic")``, the
dynamic-stiffness method refined to near machine precision). The arms:

- a tube cantilever carrying a 1000 kg mass 1 m off its axis through a stiff, nearly massless
  arm (E I ratio 1e8), and a 2 m steel strip carrying a 200 kg body on a stiff light 0.5 m arm
  at 90 degrees (E I ratios 1e6, 1e8, 1e10): in exudyn's absolute coordinates the rounding of
  the stiff link's entries times its rigid motion put them off by 5e-3 (the tube) and 7e-2 to
  990 % (the strip, Timoshenko);
- three thin links carrying a thick one (h = 1 mm, 1 mm, 1 mm, 100 mm), and the two thin
  links carrying a thick one of tests/fem/test_default_mesh.py;
- pinned joints anywhere (mechanisms: one rigid-body mode per pin), a pinned shoulder at 512
  elements a link, elbow springs from 1e-6 to 1e18 N m/rad;
- meshes too coarse for the modes asked (warned, or refused).

TARGET is what exudyn promises (fem/exudyn_model.py, PROMISED_RTOL).
"""

from __future__ import annotations

import functools
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from fem import exudyn_model as em
from flexmodes.cases import load_case
from flexmodes.cli import main
from flexmodes.errors import AccuracyWarning, SolverError
from flexmodes.model import Joint, Link, Manipulator, Material, Rectangle, Tube
from flexmodes.solvers import solve as solve_with

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli")

#: exudyn's promise at its default mesh.
TARGET = em.PROMISED_RTOL
#: A converged eigen solve's normwise backward error: a few eps times sqrt(n) (measured at
#: most 3e-15 on these arms).
BACKWARD_TOL = 1e-13
#: On a mesh in the range of h^4 convergence the estimate from a twice finer mesh is within
#: this factor of the true error (measured 0.90 to 0.99 on the two-link arm at 2 elements
#: a link, modes 3 to 6).
ESTIMATE_FACTOR = 2.0

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
ALUMINIUM = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)


def eccentric_mass(ratio: float) -> Manipulator:
    """A 2 m steel tube cantilever (100 x 5 mm) carrying 1000 kg 1 m off its axis, at the
    end of a second link at 90 degrees: the same section, E ``ratio`` times steel's and a
    density of 1e-3 kg/m^3 (a stiff, nearly massless arm)."""
    tube = Tube(diameter=0.1, wall=0.005)
    stiff = Material(youngs_modulus=210e9 * ratio, density=1e-3, poisson_ratio=0.3)
    return Manipulator(
        name="eccentric mass",
        links=(
            Link(length=2.0, material=STEEL, section=tube),
            Link(length=1.0, material=stiff, section=tube, tip_mass=1000.0),
        ),
        joints=(Joint(), Joint(angle_deg=90.0)),
    )


def steel_strip(ratio: float) -> Manipulator:
    """A 2 m steel strip (50 x 5 mm) carrying a 200 kg body (2 kg m^2) on a 0.5 m arm at 90
    degrees: the same section, E ``ratio`` times steel's, a tenth of its density."""
    strip = Rectangle(width=0.05, thickness=0.005)
    stiff = Material(youngs_modulus=210e9 * ratio, density=780.0, poisson_ratio=0.3)
    return Manipulator(
        name="steel strip",
        links=(
            Link(length=2.0, material=STEEL, section=strip),
            Link(length=0.5, material=stiff, section=strip, tip_mass=200.0, tip_inertia=2.0),
        ),
        joints=(Joint(), Joint(angle_deg=90.0)),
    )


def thin_thin_thin_thick() -> Manipulator:
    """Three 1 m aluminium links of h = 1 mm carrying a fourth of h = 100 mm (E I 1e6 times
    theirs) with a 5 kg payload, folded at 30, 60 and -45 degrees."""

    def link(h: float, mass: float = 0.0) -> Link:
        section = Rectangle(width=0.03, thickness=h)
        return Link(length=1.0, material=ALUMINIUM, section=section, tip_mass=mass)

    return Manipulator(
        name="thin links, thick link",
        links=(link(0.001), link(0.001), link(0.001), link(0.1, 5.0)),
        joints=(Joint(), Joint(angle_deg=30.0), Joint(angle_deg=60.0), Joint(angle_deg=-45.0)),
    )


def thin_thin_thick() -> Manipulator:
    """The arm of tests/fem/test_default_mesh.py (found by a fuzz of fem): two thin links
    (L/h ~ 500) carrying a thick one (L/h = 5.7, E I 1e6 times theirs) on a shoulder spring."""

    def link(length: float, h: float, m: float = 0.0, j: float = 0.0) -> Link:
        sec = Rectangle(width=0.03, thickness=h)
        return Link(length=length, material=ALUMINIUM, section=sec, tip_mass=m, tip_inertia=j)

    return Manipulator(
        name="thin links, thick link",
        links=(
            link(1.02455, 0.00154),
            link(0.73399, 0.0015655),
            link(0.83055, 0.146695, 1.839, 8.856e-3),
        ),
        joints=(
            Joint(stiffness=5.2344e4),
            Joint(angle_deg=96.666),
            Joint(angle_deg=119.259),
        ),
    )


@functools.cache
def _exact(arm: Manipulator, theory: str, modes: int) -> np.ndarray:
    return solve_with(arm, solver="analytic", theory=theory, modes=modes).frequencies_hz


def _errors(result, exact: np.ndarray) -> np.ndarray:
    """Relative frequency errors; exact zeros (rigid-body modes) must come out exactly."""
    rigid = exact == 0.0
    assert np.array_equal(result.frequencies_hz == 0.0, rigid)
    return np.abs(result.frequencies_hz[~rigid] / exact[~rigid] - 1.0)


def _quiet(arm: Manipulator, theory: str, modes: int, elements=None):
    """exudyn's result, asserting that it raised no AccuracyWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        result = em.solve(arm, theory=theory, modes=modes, elements=elements)
    assert result.accuracy.met
    assert result.accuracy.backward_error.max() < BACKWARD_TOL
    return result


# --------------------------------------------------------------------------------------------
# Stiff links, stiff and soft joints, mechanisms: within the promise, without a warning
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
def test_stiff_arm_eccentric_mass(theory):
    arm = eccentric_mass(1e8)
    result = _quiet(arm, theory, 8)
    assert _errors(result, _exact(arm, theory, 8)).max() <= TARGET


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("ratio", [1e6, 1e8, 1e10])
def test_steel_strip_with_a_body_on_a_stiff_arm(ratio, theory):
    arm = steel_strip(ratio)
    result = _quiet(arm, theory, 8)
    assert _errors(result, _exact(arm, theory, 8)).max() <= TARGET


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("arm", [thin_thin_thin_thick(), thin_thin_thick()], ids=["4", "3"])
def test_thin_links_carrying_a_thick_one(arm, theory):
    result = _quiet(arm, theory, 8)
    assert _errors(result, _exact(arm, theory, 8)).max() <= TARGET


@pytest.mark.parametrize("theory", THEORIES)
def test_pinned_arm_at_a_fine_mesh(theory):
    """512 elements a link, far finer than needed: the pin's mode exactly 0 Hz, the elastic
    ones within the promise. The Timoshenko elements' rounding grows with the mesh (measured
    4e-6 here, against 6e-7 at the default mesh); the estimate counts it four times over and
    may warn, then with the advice to use fewer elements, never falsely reassuring."""
    arm = load_case(CASES / "two_link_paper.toml").with_joint_stiffness(1, 0.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        result = em.solve(arm, theory=theory, modes=8, elements=512)
    assert result.frequencies_hz[0] == 0.0
    error = _errors(result, _exact(arm, theory, 8))
    assert error.max() <= TARGET
    assert result.accuracy.frequency_error.max() >= error.max()
    assert all("use fewer elements" in str(w.message) for w in caught)
    if theory == "euler-bernoulli":
        assert not caught


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("pins", [(1, 2, 3), (2, 3), (1, 3)])
def test_mechanisms_give_one_rigid_body_mode_per_pin(pins, theory):
    """Each rigid-body mode is a motion of the mechanism without strain (K z = 0 exactly),
    the elastic modes are M-orthogonal to them and within the promise."""
    arm = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    for joint in pins:
        arm = arm.with_joint_stiffness(joint, 0.0)
    result = _quiet(arm, theory, 8)
    assert result.details["rigid_body_modes"] == len(pins)
    assert _errors(result, _exact(arm, theory, 8)).max() <= TARGET
    model = em.build(arm, theory=theory, elements=4)
    found = em.eigen(model, em.linearise(model), modes=len(pins) + 2)
    z = found.coordinates
    assert not np.any(found.stiffness @ z[:, : len(pins)])
    gram = z.T @ (found.mass @ z)
    assert np.allclose(gram, np.eye(len(pins) + 2), atol=1e-12)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("stiffness", [1e13, 1e15, 1e18, 1e-4, 1e-6])
def test_extreme_elbow_springs(stiffness, theory):
    """Springs far stiffer than the links (E I / L ~ 2e3 N m) act as rigid joints, far softer
    ones as pins with a slow rocking mode; the spring acts on its joint rotation psi alone, so
    neither is lost to rounding (before: 1e-5 to 40 % on mode 1)."""
    arm = load_case(CASES / "two_link_paper.toml").with_angles([45.0])
    arm = arm.with_joint_stiffness(2, stiffness)
    result = _quiet(arm, theory, 6)
    assert _errors(result, _exact(arm, theory, 6)).max() <= TARGET


@pytest.mark.parametrize("theory", THEORIES)
def test_fifty_modes_meet_the_promise(theory):
    """The default mesh for the 50th mode (some 330 elements a link) would give the
    slender arm's first modes (L/h = 833) rounding noise near 1e-5 (Timoshenko); they come
    from a coarser mesh of their own (a second band)."""
    arm = load_case(CASES / "two_link_paper.toml").with_angles([45.0])
    result = _quiet(arm, theory, 50)
    assert _errors(result, _exact(arm, theory, 50)).max() <= TARGET
    if theory == "timoshenko":
        assert len(result.details["bands"]) == 2


def micro_tube_carrying_tonnes() -> Manipulator:
    """Found by the fuzz (tests/fem/test_fuzz_exudyn.py): a 0.1 m titanium tube of 0.24 mm
    (2e-8 kg) from a pinned shoulder, carrying two 2 m steel tubes of 0.5 m at 90 degrees
    (3.2 t), a steel block and, through a second pin, a thin steel tube."""
    ti = Material(youngs_modulus=110e9, density=4430.0, poisson_ratio=0.34)
    big = Tube(diameter=0.501336, wall=0.075919)
    return Manipulator(
        name="micro tube",
        links=(
            Link(length=0.1, material=ti, section=Tube(diameter=0.000242958, wall=0.0000607395)),
            Link(length=2.005346, material=STEEL, section=big),
            Link(length=2.005346, material=STEEL, section=big),
            Link(
                length=0.667964,
                material=STEEL,
                section=Rectangle(width=0.652196, thickness=0.15782),
            ),
            Link(
                length=0.683131, material=STEEL, section=Tube(diameter=0.0298433, wall=0.00714466)
            ),
        ),
        joints=(
            Joint(stiffness=0.0),
            Joint(angle_deg=90.0),
            Joint(),
            Joint(stiffness=0.0),
            Joint(angle_deg=39.361),
        ),
    )


def test_a_light_link_carrying_tonnes_from_a_pin_is_warned_on_every_mode():
    """The tube's own motion moves the tonnes as the shoulder pin's rotation does: its mass
    condensed on the pins is a small difference of large terms (2e-2 of it rounded), and the
    frequencies carry errors that no second mesh shows (measured 6.6e-3 on mode 12, which
    the second mesh estimated at 1e-8). exudyn says so on every elastic mode."""
    arm = micro_tube_carrying_tonnes()
    with pytest.warns(AccuracyWarning, match="condensed on the pins") as caught:
        result = em.solve(arm, theory="euler-bernoulli", modes=12)
    warned = {m for w in caught if issubclass(w.category, AccuracyWarning) for m in w.message.modes}
    elastic = set((np.flatnonzero(result.frequencies_hz > 0) + 1).tolist())
    assert elastic <= warned
    error = _errors(result, _exact(arm, "euler-bernoulli", 12))
    assert error.max() > TARGET  # the warning is not idle


# --------------------------------------------------------------------------------------------
# The accuracy statement: estimates, warnings, refusals
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
def test_the_estimate_tracks_the_error_of_a_coarse_mesh(theory):
    arm = load_case(CASES / "two_link_paper.toml").with_angles([45.0])
    with pytest.warns(AccuracyWarning):
        result = em.solve(arm, theory=theory, modes=6, elements=2)
    error = _errors(result, _exact(arm, theory, 6))
    estimate = result.accuracy.frequency_error[result.frequencies_hz > 0]
    large = error > 1e-4
    assert large.sum() >= 3
    ratio = estimate[large] / error[large]
    assert np.all((ratio > 1.0 / ESTIMATE_FACTOR) & (ratio < ESTIMATE_FACTOR)), ratio


def test_a_mesh_too_coarse_for_the_modes_warns_naming_them():
    arm = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    with pytest.warns(AccuracyWarning) as caught:
        result = em.solve(arm, theory="timoshenko", modes=10, elements=3)
    accuracy = result.accuracy
    over = tuple(int(k) + 1 for k in np.flatnonzero(accuracy.frequency_error > TARGET))
    warned = [w.message for w in caught if issubclass(w.category, AccuracyWarning)]
    assert len(warned) == 1
    assert warned[0].modes == over and len(over) >= 3
    assert "use more elements (about" in str(warned[0])
    assert accuracy.warnings == (str(warned[0]),)
    assert not accuracy.met
    assert json.loads(json.dumps(result.to_dict()))["accuracy"]["warnings"] == [str(warned[0])]


def test_a_mesh_that_cannot_resolve_the_modes_is_refused():
    """1 element a link for 10 modes of the two-link arm: modes 5-10 off by 40x to 140x
    (estimated 41x to 104x against 2 elements a link), above the hard limit of 1."""
    arm = load_case(CASES / "two_link_paper.toml").with_angles([45.0])
    with pytest.raises(SolverError, match="not known to within its own size") as info:
        em.solve(arm, theory="euler-bernoulli", modes=10, elements=1)
    assert info.value.mode is not None and info.value.mode > 4


def test_the_command_line_exits_1_on_a_refusal_and_2_on_too_many_modes(capsys):
    case = str(CASES / "two_link_paper.toml")
    assert main(["solve", case, "--solver", "exudyn", "--elements", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("flexmodes: solver exudyn (mode") and len(err.splitlines()) == 1
    assert main(["solve", case, "--solver", "exudyn", "--elements", "2", "--modes", "40"]) == 2
    err = capsys.readouterr().err
    assert "degrees of freedom" in err and len(err.splitlines()) == 1


def test_warnings_reach_the_command_line_as_one_line_each(capsys):
    case = str(CASES / "three_link_industrial.toml")
    assert main(["solve", case, "--solver", "exudyn", "--elements", "3", "--json"]) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexmodes: warning: solver exudyn (modes")
    doc = json.loads(captured.out)
    assert doc["accuracy"]["met"] is False
    assert doc["accuracy"]["promised_rtol"] == TARGET
    assert len(doc["accuracy"]["backward_error"]) == 10


def test_the_default_mesh_states_its_accuracy():
    """Bundled cases at the default mesh: no warning, estimates within the promise and
    within a factor of the true error where that is above rounding."""
    arm = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    result = _quiet(arm, "euler-bernoulli", 10)
    error = _errors(result, _exact(arm, "euler-bernoulli", 10))
    estimate = result.accuracy.frequency_error
    assert estimate.max() <= TARGET
    clear = error > 1e-8
    assert np.all(estimate[clear] > error[clear] / ESTIMATE_FACTOR)
    d = result.details["error_estimate"]
    assert d["second_mesh"] == "coarser" and d["ratio"] >= 2.0
    assert d["elements"] == [math.floor(n / 2) for n in result.details["elements"]]
