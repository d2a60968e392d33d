"""The accuracy of a refined root, measured around it: the rule both exact methods state by.

After a root r is refined, the method's own sign test (the Wittrick-Williams count for the
dynamic stiffness, the determinant's sign for the paper method) is evaluated at r (1 -/+ d)
for each relative step d of PROBE_STEPS inside the root's neighbourhood free of other roots
and poles, and so is its determinant f:

- the sign test must say "below the root" at r (1 - d) and "above" at r (1 + d); where it does
  not, rounding decides it within d of the root, the test is repeated at four steps a decade
  (PROBE_FILL), and the root is known only to PROBE_GRADING times the largest step at which
  it fails;
- the secant of f through each pair must meet at r: its distance from r (2 d where f does not
  change sign across the pair), times PROBE_SCATTER, measures how far rounding moves f's
  zero. A pair whose truncation (about d^2 / room) could exceed PROBE_BIAS, or that straddles
  a point where f jumps (a regime breakpoint of the basis), is left out.

Where rounding blurs the determinant (a stiffness or mass contrast the method's coordinates
cannot carry) the sign test fails in a band around the root and the secants scatter over it:
the band, not the last refinement step, is the root's accuracy. Calibrated against roots
computed in 50 to 400 digits (tests/analytic/test_accuracy.py).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Relative steps of the first probes.
PROBE_STEPS = np.array([1e-12, 1e-10, 1e-8, 1e-6])

#: The steps checked where the sign test fails at some step of PROBE_STEPS: four a decade
#: over the same range, so that the band in which rounding decides the test is sampled
#: densely (its failures are sporadic: a three-link arm's count failed at 1e-10 but not at
#: 1e-9, 1e-8, 1e-7, with its root 4.3e-8 off); the root is then known to PROBE_GRADING times
#: the largest step at which the test fails (against mpmath roots of fuzzed arms the root's
#: error stayed below half that step).
PROBE_FILL = np.geomspace(1e-12, 1e-6, 25)
PROBE_GRADING = 10.0

#: The secants' largest distance from the root, times this, is a measure of the root's error:
#: each is one sample of how far rounding moves the determinant's zero (the root's own error
#: reached 2.6 times the largest sample on fuzzed arms).
PROBE_SCATTER = 3.0

#: A probe pair's secant is used only where its truncation (about d^2 / room, room the
#: relative distance to the nearest other root or pole) is below this (it adds at most 3e-13
#: to a statement, below any that warns; at 1e-16 the pairs at 1e-10 were left out next to
#: close roots, and with them the only sign of a smooth error of 1.2e-11, mode 38 of a fuzzed
#: four-link arm, stated 7.8e-12).
PROBE_BIAS = 1e-13

#: The method's probe of the roots ``index`` at the relative ``steps``: whether the sign test
#: fails at each (root, step) and the secant's distance from the root, each (len(index), k).
Probe = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def pairs(roots: np.ndarray, room: np.ndarray, steps: np.ndarray):
    """The probe pairs inside each root's neighbourhood: (rows, cols) into (roots, steps),
    the steps d and the points r (1 - d), r (1 + d)."""
    rows, cols = np.nonzero(steps[None, :] < 0.5 * room[:, None])
    d = steps[cols]
    return rows, cols, d, roots[rows] * (1.0 - d), roots[rows] * (1.0 + d)


def secant_distance(
    roots: np.ndarray,
    d: np.ndarray,
    room: np.ndarray,
    x_lo: np.ndarray,
    x_hi: np.ndarray,
    ratio: np.ndarray,
    jumps: np.ndarray,
) -> np.ndarray:
    """The relative distance from each root of the secant of f through (x_lo, f_lo) and
    (x_hi, f_hi), ``ratio`` = f_hi / f_lo (2 d where f does not change sign across the pair);
    0 for pairs left out (truncation above PROBE_BIAS, or a point of ``jumps``, ascending,
    between them). All shape (k,) but ``jumps``."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x_sec = x_lo + (x_hi - x_lo) / (1.0 - ratio)
    bracketing = np.isfinite(x_sec) & (ratio < 0)
    straddle = np.searchsorted(jumps, x_lo) != np.searchsorted(jumps, x_hi)
    used = (d * d <= PROBE_BIAS * room) & ~straddle
    dist = np.where(bracketing, np.abs(x_sec - roots) / roots, 2.0 * d)
    return np.where(used, dist, 0.0)


def measured(count: int, probe: Probe) -> np.ndarray:
    """The accuracy of ``count`` roots (relative, shape (count,)) from the method's ``probe``
    at PROBE_STEPS, and at PROBE_FILL for the roots whose sign test failed somewhere."""
    if count == 0:
        return np.zeros(0)
    steps = PROBE_STEPS
    fails, dist = probe(np.arange(count), PROBE_STEPS)
    blurred = np.flatnonzero(fails.any(axis=1))
    if blurred.size:
        f2, d2 = probe(blurred, PROBE_FILL)
        steps = np.concatenate([PROBE_STEPS, PROBE_FILL])
        fails = np.concatenate([fails, np.zeros((count, PROBE_FILL.size), dtype=bool)], axis=1)
        dist = np.concatenate([dist, np.zeros((count, PROBE_FILL.size))], axis=1)
        fails[blurred, PROBE_STEPS.size :] = f2
        dist[blurred, PROBE_STEPS.size :] = d2
    band = np.max(np.where(fails, steps[None, :], 0.0), axis=1)
    return np.maximum(PROBE_GRADING * band, PROBE_SCATTER * dist.max(axis=1))


__all__ = ["PROBE_FILL", "PROBE_STEPS", "measured", "pairs", "secant_distance"]
