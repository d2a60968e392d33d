"""Wall-clock timing for the benchmark suite: medians after a warm-up, interleaved pairs, fits.

Every time the suite reports is a :class:`Timing`: the median of ``repeats`` timed calls made
after ``warmup`` untimed ones (imports, caches, first-touch allocations), with the smallest
and largest sample as its spread. Ratios between two solvers are taken round by round from
calls interleaved A B A B ... (:func:`paired`), so that a slow spell of the machine (other jobs
on the two cores) slows both members of a round and cancels in their ratio.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Timing:
    """Wall times of repeated calls of one function.

    Attributes
    ----------
    median_s, min_s, max_s : float
        Median, smallest and largest of the timed calls, s.
    samples_s : tuple of float
        Every timed call, s, in the order made.
    """

    median_s: float
    min_s: float
    max_s: float
    samples_s: tuple[float, ...]

    @classmethod
    def of(cls, samples: list[float] | tuple[float, ...]) -> Timing:
        """The timing of ``samples`` (s; at least one)."""
        if not samples:
            raise ValueError("samples must hold at least one time; got none")
        return cls(
            median_s=float(statistics.median(samples)),
            min_s=float(min(samples)),
            max_s=float(max(samples)),
            samples_s=tuple(float(s) for s in samples),
        )

    @property
    def repeats(self) -> int:
        """Number of timed calls."""
        return len(self.samples_s)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready numbers (s)."""
        return {
            "median_s": self.median_s,
            "min_s": self.min_s,
            "max_s": self.max_s,
            "repeats": self.repeats,
            "samples_s": list(self.samples_s),
        }


@dataclass(frozen=True)
class Ratio:
    """Round-by-round ratios of two interleaved timings.

    Attributes
    ----------
    median, min, max : float
        Median, smallest and largest of t_slow / t_fast over the rounds.
    rounds : int
    """

    median: float
    min: float
    max: float
    rounds: int

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready numbers."""
        return {"median": self.median, "min": self.min, "max": self.max, "rounds": self.rounds}


def _clock(fn: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def time_call(fn: Callable[[], Any], *, repeats: int, warmup: int = 1) -> tuple[Timing, Any]:
    """Time ``fn()``: ``warmup`` untimed calls, then ``repeats`` timed ones.

    Parameters
    ----------
    fn : callable
        Called without arguments.
    repeats : int
        Timed calls, >= 1.
    warmup : int
        Untimed calls before them, >= 0.

    Returns
    -------
    timing : Timing
    result : object
        What the last call returned.
    """
    _check_count("repeats", repeats, 1)
    _check_count("warmup", warmup, 0)
    out = None
    for _ in range(warmup):
        out = fn()
    samples = []
    for _ in range(repeats):
        t, out = _clock(fn)
        samples.append(t)
    return Timing.of(samples), out


def median_call(fn: Callable[[], Any], *, repeats: int) -> tuple[float, Any]:
    """Median wall time (s) of ``repeats`` timed calls of ``fn()`` after one warm-up, and what
    the last call returned (:func:`time_call` without the spread)."""
    timing, out = time_call(fn, repeats=repeats)
    return timing.median_s, out


def repeats_for(first_s: float, *, budget_s: float, least: int, most: int) -> int:
    """How many timed calls fit in ``budget_s`` for a call that took ``first_s``, in [least, most].

    The warm-up call's time sets the count, so that cheap calls are repeated often (their
    median is then stable against the scheduler's noise) and expensive ones only ``least``
    times (the suite must finish in minutes).
    """
    if first_s <= 0.0:
        return most
    return int(min(most, max(least, math.floor(budget_s / first_s))))


def adaptive_time(
    fn: Callable[[], Any], *, budget_s: float, least: int, most: int
) -> tuple[Timing, Any]:
    """Time ``fn()`` after one warm-up, repeating it as often as :func:`repeats_for` allows.

    Returns
    -------
    timing : Timing
    result : object
        What the warm-up call returned (the timed calls compute the same).
    """
    first, out = _clock(fn)
    repeats = repeats_for(first, budget_s=budget_s, least=least, most=most)
    timing, _ = time_call(fn, repeats=repeats, warmup=0)
    return timing, out


def paired(
    fns: Mapping[str, Callable[[], Any]], *, rounds: int, warmup: int = 1
) -> dict[str, Timing]:
    """Time several functions interleaved: round after round, each once, in a fixed order.

    Parameters
    ----------
    fns : mapping of str to callable
        The functions, by name (at least two).
    rounds : int
        Timed rounds, >= 1; each function is called once a round.
    warmup : int
        Untimed rounds before them.

    Returns
    -------
    dict of str to Timing
        The samples of each function; sample r of every function is from round r.
    """
    if len(fns) < 2:
        raise ValueError(f"fns must hold at least two functions to pair; got {len(fns)}")
    _check_count("rounds", rounds, 1)
    _check_count("warmup", warmup, 0)
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    samples: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            samples[name].append(_clock(fn)[0])
    return {name: Timing.of(s) for name, s in samples.items()}


def ratio(slow: Timing, fast: Timing) -> Ratio:
    """t_slow / t_fast round by round (both from the same :func:`paired` call)."""
    if slow.repeats != fast.repeats:
        raise ValueError(
            f"slow and fast must come from the same rounds; got {slow.repeats} and "
            f"{fast.repeats} samples"
        )
    r = np.asarray(slow.samples_s) / np.asarray(fast.samples_s)
    return Ratio(median=float(np.median(r)), min=float(r.min()), max=float(r.max()), rounds=len(r))


def fit_exponent(x: np.ndarray | list[float], t: np.ndarray | list[float]) -> float:
    """Least-squares slope of log t against log x (the p of t ~ x^p)."""
    x, t = np.asarray(x, float), np.asarray(t, float)
    if x.shape != t.shape or x.size < 2:
        raise ValueError(
            f"x and t must be two arrays of the same length >= 2; got shapes {x.shape}, {t.shape}"
        )
    return float(np.polyfit(np.log(x), np.log(t), 1)[0])


def _check_count(name: str, value: int, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ValueError(f"{name} must be an integer >= {least}; got {value!r}")


def ms(seconds: float) -> str:
    """``seconds`` as milliseconds for the report, three significant digits (``"12.3 ms"``)."""
    return f"{1e3 * seconds:.3g} ms"
