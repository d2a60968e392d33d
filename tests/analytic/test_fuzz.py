"""A bounded fuzz of both exact methods on random arms (tests/arm_strategies.py): 1-6 links,
slenderness 4..2000, six materials, bodies up to 100 link masses, springs 1e-2..1e12 N m/rad,
pins anywhere, every theory.

Asserted on every drawn arm, with no reference but the methods and the mechanics:

- both methods agree, mode by mode, to the sum of their stated accuracies (the rigid-body
  modes exactly: as many 0.0 as the arm has pins);
- invariants, each to the stated accuracies: turning the arm about its base (theta_1) or
  mirroring it (every angle negated) changes no frequency; a heavier body never raises one; a
  stiffer joint never lowers one; the geometrically similar arm, lengths times s = 2^k, has
  every frequency over s;
- nothing but a documented error (SolverError, with its reason) ever comes out.

Derandomized (the same arms on every run) and bounded for CI; ``FLEXMODES_FUZZ_PROFILE=long``
draws many more (about 20 minutes on one core). Arms the fuzz once failed on are kept as
examples here and as regression tests in tests/analytic/test_accuracy.py.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
from arm_strategies import heavier, mirrored, problems, similar, stiffer, turned
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import analytic
from flexmodes.errors import SolverError

LONG = os.environ.get("FLEXMODES_FUZZ_PROFILE", "") == "long"

#: Drawn arms per property: bounded for CI (about 40 s for the three properties together on
#: the 2-core CI machine), many more on demand.
EXAMPLES = 400 if LONG else 12

#: Modes asked of each arm: up to 60 on demand; fewer in CI (more modes mostly cost time).
MAX_MODES = 60 if LONG else 16

SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _solve(arm, theory, modes, method="dynamic-stiffness"):
    """The method's frequencies (rad/s) and stated accuracies, or None for a documented
    refusal (SolverError with a reason); anything else propagates and fails the test."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            found = analytic.natural_modes(arm, theory=theory, modes=modes, method=method)
    except SolverError as exc:
        assert exc.reason, exc
        return None
    omega = found.omega
    acc = np.asarray(found.details["accuracy"], dtype=float)
    assert omega.shape == (modes,) and acc.shape == (modes,)
    assert np.all(np.isfinite(omega)) and np.all(np.diff(omega) >= 0.0)
    pins = min(arm.n_pins, modes)
    assert np.all(omega[:pins] == 0.0) and np.all(omega[pins:] > 0.0)
    assert np.all(acc >= 0.0) and np.all(acc[:pins] == 0.0)
    return omega, acc


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(a - b) / b, 0 where both are the exact 0 of a rigid-body mode."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = (a - b) / b
    return np.where((a == 0.0) & (b == 0.0), 0.0, out)


@SETTINGS
@given(draw=problems(max_modes=MAX_MODES))
def test_both_exact_methods_agree_to_their_stated_accuracy(draw) -> None:
    ds = _solve(draw.arm, draw.theory, draw.modes)
    pa = _solve(draw.arm, draw.theory, draw.modes, "paper")
    if ds is None or pa is None:
        return
    (w_ds, a_ds), (w_pa, a_pa) = ds, pa
    gap = np.abs(_relative(w_ds, w_pa))
    assert np.all(gap <= a_ds + a_pa), (int(np.argmax(gap / (a_ds + a_pa + 1e-300))) + 1, gap)


@SETTINGS
@given(draw=problems(max_modes=MAX_MODES), data=st.data())
def test_turned_mirrored_and_similar_arms_have_the_same_frequencies(draw, data) -> None:
    arm, theory, modes = draw.arm, draw.theory, draw.modes
    base = _solve(arm, theory, modes)
    if base is None:
        return
    w0, a0 = base
    s = 2.0 ** data.draw(st.integers(-4, 4), label="log2 s")
    cases = [
        ("turned", turned(arm, data.draw(st.floats(-180.0, 180.0), label="theta_1")), 1.0),
        ("mirrored", mirrored(arm), 1.0),
        ("similar", similar(arm, s), s),
    ]
    for name, other, scale in cases:
        got = _solve(other, theory, modes)
        assert got is not None, name
        w1, a1 = got
        gap = np.abs(_relative(w1 * scale, w0))
        assert np.all(gap <= a0 + a1), (name, int(np.argmax(gap - a0 - a1)) + 1, gap.max())


@SETTINGS
@given(draw=problems(max_modes=MAX_MODES), data=st.data())
def test_heavier_never_higher_and_stiffer_never_lower(draw, data) -> None:
    arm, theory, modes = draw.arm, draw.theory, draw.modes
    base = _solve(arm, theory, modes)
    if base is None:
        return
    w0, a0 = base
    k = data.draw(st.integers(0, arm.n_links - 1), label="link")
    got = _solve(heavier(arm, k), theory, modes)
    assert got is not None
    w1, a1 = got
    rise = _relative(w1, w0)
    assert np.all(rise <= a0 + a1), ("heavier", int(np.argmax(rise - a0 - a1)) + 1, rise.max())
    j = data.draw(st.integers(0, arm.n_links - 1), label="joint")
    other = stiffer(arm, j)
    if other is None:
        return
    got = _solve(other, theory, modes)
    assert got is not None
    w2, a2 = got
    # (a stiffened pin loses its rigid-body mode: 0 below a positive frequency is no fall)
    with np.errstate(divide="ignore", invalid="ignore"):
        fall = np.where(w0 > 0.0, (w0 - w2) / w2, 0.0)
    assert np.all(fall <= a0 + a2), ("stiffer", int(np.argmax(fall - a0 - a2)) + 1, fall.max())


def _hair_between_two_tubes():
    """Drawn by the long profile of the agreement test above (seeded hypothesis run): a steel
    tube, a 50 micrometre steel hair and a stout 3 m tube, all joints pinned."""
    from flexmodes.model import Joint, Link, Manipulator, Material, Tube

    steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)

    def tube(length, diameter, wall):
        section = Tube(diameter=diameter, wall=wall)
        return Link(length=length, material=steel, section=section)

    return Manipulator(
        name="hair between two tubes",
        links=(tube(0.1, 0.025, 0.00625), tube(0.1, 5e-5, 6.25e-6), tube(3.0, 0.75, 0.1875)),
        joints=(Joint(angle_deg=0.0, stiffness=None),) * 3,
    )


def test_a_hair_between_two_tubes_agrees_to_the_stated_accuracy() -> None:
    """Mode 23 differed by 9.7e-12 between the methods while they stated 2.9e-13
    (dynamic stiffness) and 1e-12 (paper). The dynamic-stiffness root was the one off
    (mpmath: the paper root is exact to 1e-16): its count, factored link by link, is noise
    over 2.5e-11 of the root, and the bracket it gave ended below the true root, with no
    room for the probes. The perturbation bound of the factorisation
    (analytic.dynamic_stiffness.roots._factorisation_error) now states 1.6e-10."""
    arm = _hair_between_two_tubes()
    ds = _solve(arm, "inextensible", 23)
    pa = _solve(arm, "inextensible", 23, "paper")
    assert ds is not None and pa is not None
    (w_ds, a_ds), (w_pa, a_pa) = ds, pa
    assert np.all(np.abs(_relative(w_ds, w_pa)) <= a_ds + a_pa)
