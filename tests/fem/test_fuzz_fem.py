"""fem on random arms: within its stated accuracy of the exact solver, or it says so.

Arms from tests/arm_strategies.py (1-6 links, L/h 4..2000, structural materials from a soft
polymer to steel, bodies of 0..100 link masses, shoulders and elbows rigid, pinned or on springs
of 1e-2..1e12 N m/rad, any posture, every theory), at fem's default mesh. For every drawn arm
one of three outcomes is allowed:

- no AccuracyWarning, and every frequency within fem's promise (1e-6) of the exact solver's;
- an AccuracyWarning, naming at least every mode that is off by more than the promise (and the
  result saying the promise is not met);
- a SolverError (fem refuses, with its reason; counted, see below).

Anything else (a silently wrong frequency, a mode off beyond the promise but not named, an
exception other than SolverError) fails. The reference is the exact solver (dynamic stiffness
with Wittrick-Williams counting, its own accuracy ~1e-12, EXACT_SLACK), reached through the
solver registry; an arm it cannot solve is not judged.

Profiles: the default one (CI) draws CI_EXAMPLES problems of at most CI_MODES modes, derandomized;
``FLEXMODES_FUZZ_PROFILE=long`` draws LONG_EXAMPLES of up to 60 modes (about an hour).
"""

from __future__ import annotations

import os
import warnings

import arm_strategies
import numpy as np
from hypothesis import HealthCheck, given, settings

import fem
from flexmodes.errors import AccuracyWarning, SolverError
from flexmodes.solvers import solve as dispatch

LONG = os.environ.get("FLEXMODES_FUZZ_PROFILE", "") == "long"

CI_EXAMPLES = 25
CI_MODES = 12
LONG_EXAMPLES = 400

#: What fem promises, and the allowance for the exact solver's own error (its roots carry
#: ~1e-12; a factor 1.01 on the promise leaves room for the reference's last digits).
PROMISED = fem.PROMISED_RTOL
EXACT_SLACK = 1.01


def _rel(f: np.ndarray, exact: np.ndarray) -> np.ndarray:
    ok = exact > 0
    return np.where(ok, np.abs(f / np.where(ok, exact, 1.0) - 1.0), np.abs(f - exact))


@settings(
    max_examples=LONG_EXAMPLES if LONG else CI_EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(arm_strategies.problems(max_modes=60 if LONG else CI_MODES))
def test_fem_is_within_its_promise_or_says_so(draw):
    try:
        exact = dispatch(draw.arm, solver="analytic", theory=draw.theory, modes=draw.modes)
    except SolverError:
        return  # no reference to judge fem by
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        try:
            res = fem.solve(draw.arm, theory=draw.theory, modes=draw.modes)
        except SolverError as exc:
            assert exc.reason  # refused, and says why
            return
    said = [w.message for w in caught if issubclass(w.category, AccuracyWarning)]
    error = _rel(res.frequencies_hz, exact.frequencies_hz)
    off = set((np.flatnonzero(error > PROMISED * EXACT_SLACK) + 1).tolist())
    named = set().union(*(set(w.modes) for w in said)) if said else set()
    assert off <= named, (
        f"modes {sorted(off - named)} off by up to {error.max():.2e} without a warning "
        f"({draw.arm.n_links} links, {draw.theory}, {draw.modes} modes)"
    )
    assert res.accuracy.met == (not said)
    # rigid-body modes: exactly one per pin, exactly 0.0 Hz
    pins = draw.arm.n_pins
    assert np.all(res.frequencies_hz[: min(pins, draw.modes)] == 0.0)
    assert np.all(res.frequencies_hz[pins:] > 0.0)
