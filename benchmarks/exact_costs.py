"""Where the exact solver's time goes: its evaluations against everything around them.

The exact solver (``analytic.solve``, dynamic-stiffness method) spends its time in four
nested parts, each timed here by wrapping the function that does it, in this process, for
the duration of the measurement only:

- **evaluations**: the batches of trial frequencies at which the members, the link-by-link
  factorisation (or, on short chains, the assembled determinant) and the count are
  evaluated (``analytic.dynamic_stiffness.roots.Counter`` and the factorisation-error
  samples, ``roots._f_values``): the work a compiled evaluation engine would take over;
- **root search**: the rest of ``find_roots``, the Python and numpy work on the brackets
  between those batches (counts to brackets, refinement polynomials, probes' and bounds'
  bookkeeping);
- **plan and mode vectors**: the rest of ``natural_modes`` (the chain's plan, the DOF map,
  each root's mode vector and member coefficients);
- **shapes and result**: the rest of ``analytic.solve`` (shapes at the stations, axial
  energy shares, the accuracy statement and the result).

A posture map (``analytic.sweep``) has the first two and its own set-up. Each case is called
``repeats`` times after a warm-up; the run whose total is the median is reported, so that its
parts add up to its total. The wrappers cost about a microsecond a batch.

What it shows: the time that would remain with the evaluations free, against the targets,
and what the smallest evaluation batches cost (a few trial frequencies: about the fixed cost
every batch pays before its arithmetic). Run with ``python -m benchmarks.exact_costs``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.analytic_speed import ten_link_chain
from benchmarks.sweeps import grid
from benchmarks.timing import ms
from benchmarks.workloads import three_link
from flexmodes.blas import one_blas_thread

#: Parts of a solve, outermost last (the order of the report's columns).
PARTS: tuple[str, ...] = ("evaluations", "root_search", "plan_and_vectors", "shapes_and_result")


@dataclass(frozen=True)
class ExactCostsConfig:
    """What the breakdown measures (defaults: the full suite).

    Attributes
    ----------
    modes : int
        Modes of the three-link arm's cases.
    postures : tuple of (theta_2, theta_3), deg
    theories : tuple of str
    chain_modes : int
        Modes of the ten-link chain (tests/analytic/test_many_modes.py's), Timoshenko; 0
        leaves it out.
    map_postures : int
        Postures of the posture map's case: the first ones of the 31 x 31 grid of
        :mod:`benchmarks.sweeps` (-150 to 150 deg), 6 frequencies, Timoshenko; 0 leaves it
        out.
    repeats : int
        Timed calls of each case (after one warm-up).
    """

    modes: int = 10
    postures: tuple[tuple[float, float], ...] = ((45.0, 90.0),)
    theories: tuple[str, ...] = ("timoshenko", "euler-bernoulli")
    chain_modes: int = 200
    map_postures: int = 128
    repeats: int = 11


class _Clock:
    """Seconds and calls accumulated by the wrapped parts of one run."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Back to nothing timed."""
        self.seconds = dict.fromkeys(("evaluations", "find_roots", "natural_modes"), 0.0)
        #: (trial frequencies, seconds) of each evaluation batch
        self.sizes: list[tuple[int, float]] = []

    @property
    def batches(self) -> int:
        """Evaluation batches so far."""
        return len(self.sizes)

    @property
    def frequencies(self) -> int:
        """Trial frequencies evaluated so far."""
        return sum(m for m, _ in self.sizes)

    def timed(self, name: str, function: Callable[..., Any], *, frequencies: int = -1):
        """``function`` wrapped to add its wall time to ``name`` (and, for an evaluation,
        one batch and the size of its argument ``frequencies``, by position)."""

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent = time.perf_counter() - start
                self.seconds[name] += spent
                if frequencies >= 0:
                    self.sizes.append((int(np.size(args[frequencies])), spent))

        return wrapper


@contextlib.contextmanager
def instrumented() -> Iterator[_Clock]:
    """Wrap the exact solver's parts for the duration of the block; yields the clock, which
    the caller resets between runs (:func:`breakdown`)."""
    import analytic.dynamic_stiffness as ds
    from analytic.dynamic_stiffness import roots

    clock = _Clock()
    saved = [
        (roots.Counter, "_one", roots.Counter._one),
        (roots, "_f_values", roots._f_values),
        (ds, "find_roots", ds.find_roots),
        (ds, "natural_modes", ds.natural_modes),
    ]
    try:
        # Counter._one(self, omega, ...): omega is argument 1; _f_values(plan, ps, omega, ...)
        roots.Counter._one = clock.timed("evaluations", roots.Counter._one, frequencies=1)
        roots._f_values = clock.timed("evaluations", roots._f_values, frequencies=2)
        ds.find_roots = clock.timed("find_roots", ds.find_roots)
        ds.natural_modes = clock.timed("natural_modes", ds.natural_modes)
        yield clock
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)


def split(clock: _Clock, total_s: float) -> dict[str, float]:
    """The four parts (s) of one run from the wrapped parts' times and the run's total.

    Evaluations happen inside ``find_roots`` (and that inside ``natural_modes``): each part is
    its function's time less the parts inside it. A posture map has no ``natural_modes``:
    everything outside ``find_roots`` is its set-up, reported as ``plan_and_vectors``.
    """
    s = clock.seconds
    solve = s["natural_modes"] > 0.0
    outer = s["natural_modes"] if solve else total_s
    return {
        "evaluations": s["evaluations"],
        "root_search": s["find_roots"] - s["evaluations"],
        "plan_and_vectors": outer - s["find_roots"],
        "shapes_and_result": total_s - outer if solve else 0.0,
        "total": total_s,
    }


def breakdown(call: Callable[[], Any], *, repeats: int) -> dict[str, Any]:
    """The parts of ``call`` (one exact solve or sweep) over ``repeats`` timed runs after a
    warm-up, one BLAS thread.

    Returns
    -------
    dict
        ``parts`` (s, of the run whose total is the median: :data:`PARTS` and ``total``),
        ``batches`` and ``frequencies`` (its evaluations), ``totals_s`` (every run).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1; got {repeats!r}")
    runs = []
    with one_blas_thread(), instrumented() as clock:
        call()
        for _ in range(repeats):
            clock.reset()
            start = time.perf_counter()
            call()
            total = time.perf_counter() - start
            runs.append((split(clock, total), clock.batches, clock.frequencies, clock.sizes))
    totals = [r[0]["total"] for r in runs]
    parts, batches, frequencies, _ = runs[int(np.argsort(totals, kind="stable")[len(runs) // 2])]
    return {
        "parts": parts,
        "batches": batches,
        "frequencies": frequencies,
        "batch_cost": batch_cost([size for r in runs for size in r[3]]),
        "totals_s": totals,
    }


def batch_cost(sizes: list[tuple[int, float]]) -> dict[str, Any] | None:
    """What the smallest evaluation batches cost: their size (trial frequencies) and the
    median of their times (s), from the (m, t) of every batch; None without batches.

    A batch of a few frequencies costs about what any batch costs before its arithmetic:
    numpy's calls on small arrays, the part a compiled evaluation engine removes first.
    """
    if not sizes:
        return None
    smallest = min(m for m, _ in sizes)
    times = [t for m, t in sizes if m == smallest]
    return {"frequencies": smallest, "median_s": float(np.median(times)), "batches": len(times)}


def measure(config: ExactCostsConfig) -> dict[str, Any]:
    """The breakdown of every case of ``config``.

    Returns
    -------
    dict
        ``cases``: a list of {``label``, ``workload`` ("three_link", "chain" or "map"),
        ``modes``, ``count`` (postures of the map, else 1), and :func:`breakdown`'s keys}.
    """
    import analytic

    cases: list[tuple[str, str, int, int, Callable[[], Any]]] = []
    for theory in config.theories:
        for posture in config.postures:
            arm = three_link(posture)
            label = f"three-link arm at ({posture[0]:g}, {posture[1]:g}) deg, {theory}"

            def solve(arm=arm, theory=theory) -> Any:
                return analytic.solve(arm, theory=theory, modes=config.modes)

            cases.append((label, "three_link", config.modes, 1, solve))
    if config.chain_modes:
        chain = ten_link_chain()

        def chain_solve() -> Any:
            return analytic.solve(chain, theory="timoshenko", modes=config.chain_modes)

        cases.append(("ten-link chain, timoshenko", "chain", config.chain_modes, 1, chain_solve))
    if config.map_postures:
        angles = grid(tuple(float(a) for a in range(-150, 151, 10)))[: config.map_postures]
        arm = three_link()

        def sweep() -> Any:
            return analytic.sweep(arm, angles, theory="timoshenko", modes=6)

        label = f"posture map, {angles.shape[0]} postures, timoshenko"
        cases.append((label, "map", 6, int(angles.shape[0]), sweep))
    out = []
    for label, workload, modes, count, call in cases:
        out.append(
            {
                "label": label,
                "workload": workload,
                "modes": modes,
                "count": count,
                **breakdown(call, repeats=config.repeats),
            }
        )
    return {"cases": out}


def without_evaluations(case: dict[str, Any]) -> float:
    """Seconds of a case's reported run outside its evaluations (per posture for a sweep):
    what would remain if the evaluations cost nothing."""
    p = case["parts"]
    return (p["total"] - p["evaluations"]) / case["count"]


#: Column heads of the report's table, by part.
HEADS = {
    "evaluations": "evaluations",
    "root_search": "root search",
    "plan_and_vectors": "plan, mode vectors (map: set-up)",
    "shapes_and_result": "shapes, result",
}


def _share(case: dict[str, Any], name: str) -> str:
    p = case["parts"]
    return f"{ms(p[name])} ({100.0 * p[name] / p['total']:.0f} %)"


def _floors(res: dict[str, Any]) -> dict[str, dict[str, Any] | None]:
    """The case each summary row speaks of: the slowest three-link solve, the chain, the
    map (or None)."""
    three = [c for c in res["cases"] if c["workload"] == "three_link"]
    chain = [c for c in res["cases"] if c["workload"] == "chain"]
    sweep = [c for c in res["cases"] if c["workload"] == "map"]
    return {
        "three": max(three, key=lambda c: c["parts"]["total"]) if three else None,
        "chain": chain[0] if chain else None,
        "map": sweep[0] if sweep else None,
    }


def summary_rows(
    res: dict[str, Any], *, targets: dict[str, float]
) -> list[tuple[str, str, str, str]]:
    """Summary rows: the time each target's case spends outside its evaluations, the least
    it would take with the evaluations free (``targets``: ``exact_ms``,
    ``chain_200_modes_ms``, ``parallel_postures_per_s``)."""
    f = _floors(res)
    rows = []
    if f["three"] is not None:
        c = f["three"]
        rows.append(
            (
                f"exact, {c['modes']} modes, three-link arm, slowest case: outside the "
                "evaluations (a compiled evaluation engine's floor)",
                f"{ms(without_evaluations(c))} of {ms(c['parts']['total'])}",
                f"(to report; target of the whole <= {targets['exact_ms']:g} ms)",
                "-",
            )
        )
    if f["chain"] is not None:
        c = f["chain"]
        rows.append(
            (
                f"exact, {c['modes']} modes, ten-link chain: outside the evaluations",
                f"{ms(without_evaluations(c))} of {ms(c['parts']['total'])}",
                f"(to report; target of the whole <= {targets['chain_200_modes_ms']:g} ms)",
                "-",
            )
        )
    if f["map"] is not None:
        c = f["map"]
        rate = 1.0 / without_evaluations(c)
        rows.append(
            (
                "posture map: outside the evaluations, a core",
                f"{ms(without_evaluations(c))} a posture ({rate:.4g} postures/s at most)",
                f"(to report; target >= {targets['parallel_postures_per_s']:g} postures/s "
                "on two cores)",
                "-",
            )
        )
    return rows


def markdown(res: dict[str, Any], *, targets: dict[str, float]) -> list[str]:
    """The report's section (Markdown lines)."""
    out = [
        "## The exact solver's time, part by part",
        "",
        "Each case's time split by wrapping the solver's parts in this process "
        "(benchmarks/exact_costs.py): **evaluations** are the batches of trial frequencies at "
        "which the members, the link-by-link factorisation (or the assembled determinant) and "
        "the count are evaluated, including the factorisation-error samples; **root search** "
        "the rest of the search for the roots (brackets, refinement, probes and bounds "
        "between the batches); **plan, mode vectors** the rest of `natural_modes`; **shapes, "
        "result** the rest of `analytic.solve` (shapes at the stations, axial energy shares, "
        f"the accuracy statement). One BLAS thread; of {len(res['cases'][0]['totals_s'])} "
        "runs after a warm-up, the one whose total is the median, so that its parts add up.",
        "",
        "| case | total | "
        + " | ".join(HEADS[name] for name in PARTS)
        + " | batches, frequencies | outside the evaluations |",
        "|---|---|" + "---|" * len(PARTS) + "---|---|",
    ]
    for c in res["cases"]:
        per = " a posture" if c["workload"] == "map" else ""
        out.append(
            f"| {c['label']}, {c['modes']} modes | {ms(c['parts']['total'])} | "
            + " | ".join(_share(c, name) for name in PARTS)
            + f" | {c['batches']}, {c['frequencies']} | {ms(without_evaluations(c))}{per} |"
        )
    costs = [(c["label"], c["batch_cost"]) for c in res["cases"] if c.get("batch_cost")]
    if costs:
        out += [
            "",
            "The smallest evaluation batches, a few trial frequencies each, cost about what "
            "every batch pays before its arithmetic (numpy's calls on small arrays): "
            + "; ".join(
                f"{label}: {bc['frequencies']} frequencies in {ms(bc['median_s'])} (median "
                f"of {bc['batches']})"
                for label, bc in costs
            )
            + ".",
        ]
    f = _floors(res)
    said = []
    if f["three"] is not None:
        said.append(
            f"the slowest {f['three']['modes']}-mode solve would still take "
            f"{ms(without_evaluations(f['three']))}"
            f" (target {targets['exact_ms']:g} ms)"
        )
    if f["chain"] is not None:
        said.append(
            f"the {f['chain']['modes']}-mode chain {ms(without_evaluations(f['chain']))} (target "
            f"{targets['chain_200_modes_ms']:g} ms)"
        )
    if f["map"] is not None:
        said.append(
            f"the posture map {1.0 / without_evaluations(f['map']):.4g} postures/s a core at "
            f"most (target {targets['parallel_postures_per_s']:g} on two cores)"
        )
    if said:
        out += [
            "",
            "With its evaluations free, which is the most a compiled evaluation engine "
            "(members, assembly, factorisation, count) could give, " + "; ".join(said) + ". "
            "The targets need the root search, the mode vectors and the shapes compiled too.",
        ]
    return out


def main() -> None:
    """Print the breakdown of the full suite's cases."""
    res = measure(ExactCostsConfig())
    for case in res["cases"]:
        p = case["parts"]
        cells = ", ".join(
            f"{name} {1e3 * p[name]:.2f} ms ({100 * p[name] / p['total']:.0f} %)" for name in PARTS
        )
        print(
            f"{case['label']}, {case['modes']} modes: {1e3 * p['total']:.2f} ms = {cells}; "
            f"{case['batches']} batches, {case['frequencies']} frequencies; the smallest "
            f"batch {case['batch_cost']['frequencies']} frequencies in "
            f"{1e3 * case['batch_cost']['median_s']:.2f} ms"
        )


if __name__ == "__main__":
    main()
