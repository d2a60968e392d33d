"""exudyn on random arms: within its stated accuracy of the exact solver, or it says so.

Arms from tests/arm_strategies.py (1-6 links, L/h 4..2000, structural materials from a soft
polymer to steel so that E I differs by up to ~1e10, bodies of 0..100 link masses, shoulders
clamped, pinned or on springs of 1e-2..1e12 N m/rad, elbows rigid, on springs or pinned,
angles -180..180 degrees, 1-60 modes). exudyn has no inextensible model, so the draws are
Timoshenko and Euler-Bernoulli. On every drawn arm exudyn at its default mesh either

- refuses with one of its documented errors (SolverError: a solve it cannot deliver, with
  the reason; ValueError: an impossible request), never another exception; or
- returns every frequency within its promise (PROMISED_RTOL) of the exact solver's, with
  the rigid-body modes (0 Hz) exactly where the exact solver has them, unless an
  AccuracyWarning names that mode (and the result's accuracy statement carries its text).

The reference is ``flexmodes.solvers.solve(arm, solver="analytic", ...)``; a draw on which
it fails is rejected (the exact solver has a fuzz of its own). Seeded and bounded: the CI
profile draws CI_EXAMPLES arms; ``FLEXMODES_FUZZ_PROFILE=long`` draws LONG_EXAMPLES.
Measured: the CI profile's 20 arms (up to 20 modes) and the long profile's 600 arms (1-60
modes; 5 rejected where the exact solver failed) all hold; so do 276 arms with at least one
pinned elbow (seed 16; an earlier fuzz of 276 such arms had 21 refused with "non-positive
eigenvalue of an elastic mode").
"""

from __future__ import annotations

import os
import warnings

import arm_strategies
import numpy as np
from hypothesis import HealthCheck, given, reject, settings

from fem import exudyn_model as em
from flexmodes.errors import AccuracyWarning, SolverError
from flexmodes.solvers import solve as solve_with

#: Draws in CI (about 1.5 s each: the exact solver, exudyn's pre-solve, solve and second
#: mesh), with at most CI_MODES modes, and in the long profile (1-60 modes).
CI_EXAMPLES = 20
CI_MODES = 20
LONG_EXAMPLES = 600
LONG = os.environ.get("FLEXMODES_FUZZ_PROFILE") == "long"

THEORIES = ("timoshenko", "euler-bernoulli")


@settings(
    max_examples=LONG_EXAMPLES if LONG else CI_EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    arm_strategies.problems(theories=THEORIES)
    if LONG
    else arm_strategies.problems(theories=THEORIES, max_modes=CI_MODES)
)
def test_exudyn_is_within_its_promise_or_warns(draw):
    try:
        exact = solve_with(draw.arm, solver="analytic", theory=draw.theory, modes=draw.modes)
    except Exception:  # the exact solver's own fuzz covers its failures
        reject()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        try:
            result = em.solve(draw.arm, theory=draw.theory, modes=draw.modes)
        except (SolverError, ValueError) as exc:
            assert str(exc)  # a documented refusal with its reason
            return
    warned: set[int] = set()
    texts = []
    for w in caught:
        if issubclass(w.category, AccuracyWarning):
            warned.update(w.message.modes)
            texts.append(str(w.message))
    assert tuple(texts) == result.accuracy.warnings
    f, ref = result.frequencies_hz, exact.frequencies_hz
    rigid = ref == 0.0
    assert np.array_equal(f == 0.0, rigid), (f[:4], ref[:4])
    off = _off(f, ref) & ~rigid
    if off.any():  # is the reference itself in question there?
        for other in _second_opinions(draw):
            off &= ~_off(other, ref)
    silent = sorted(set((np.flatnonzero(off) + 1).tolist()) - warned)
    assert not silent, (silent, f[off], ref[off])


def _off(f: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Modes whose frequency is beyond exudyn's promise of the reference's (rigid: exact)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ref > 0.0, np.abs(f / ref - 1.0) > em.PROMISED_RTOL, f != ref)


def _second_opinions(draw) -> list[np.ndarray]:
    """The exact solver's frequencies by its other method (paper) and with more modes asked
    (dynamic stiffness, ``modes`` + 8): where one of them differs from the reference beyond
    exudyn's promise, the exact solver does not agree with itself, and exudyn is not judged
    there. Found by the long profile on arms of 50-250 um links carrying far heavier ones
    through pins: mode 15 of 44 came out 2.5e-3 above the paper method's and exudyn's (which
    agree to 7e-9), and mode 6 of 13 1.9e-4 above its own value when 20 modes are asked,
    exudyn converging at 1, 2 and 4 times its mesh to a value between."""
    out = []
    for method, modes in (("paper", draw.modes), (None, draw.modes + 8)):
        try:
            r = solve_with(
                draw.arm, solver="analytic", theory=draw.theory, modes=modes, method=method
            )
        except Exception:  # no second opinion from this one
            continue
        out.append(r.frequencies_hz[: draw.modes])
    return out
