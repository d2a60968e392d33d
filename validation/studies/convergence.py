"""Convergence: the relative frequency errors of fem and exudyn against the exact solution as
the mesh is refined, the fitted order of each mode, and the mesh each needs for a target.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from flexmodes.model import THEORIES, Theory
from flexmodes.results import ModalResult
from validation import plotting
from validation.checks import MIN_ORDER, REASONS, Check, explain, worst
from validation.runner import Failure, Outcome, Runner, SolveTask, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import (
    StudyReader,
    Variant,
    elapsed,
    failures,
    frequencies,
    make_variant,
)
from validation.tables import Cell, Table, cell

KEY = "convergence"
TITLE = "Convergence"
MESHED = ("fem", "exudyn")

#: A mesh whose error is within this factor of the solver's own estimate of its rounding
#: noise (``details["frequency_noise"]``, which exudyn states) is on the round-off plateau and
#: left out of the fit. exudyn's noise grows with the mesh (its stiffness entries' rounding);
#: its measured error / noise ratio reaches 3.3 on the slender two-link arm
#: (fem/exudyn_model.py, NOISE_FACTOR), so a factor 10 leaves only meshes whose error is
#: clearly truncation. Without it the paper arm's mode 3 at 45 deg (Timoshenko) was fitted
#: over 2 ... 64 elements, the last step (32 -> 64: 9.0e-8 -> 3.9e-8, noise 3.1e-8 and 8.8e-8)
#: at a local order of 1.2, which pulled the fitted order of an h^4 element to 3.49.
NOISE_MARGIN = 10.0


@dataclass(frozen=True)
class ConvergenceSpec:
    """Error against mesh size, for each variant, solver and theory.

    Attributes
    ----------
    variants : tuple of Variant
    solvers : tuple of str
    theories : tuple of str
    elements : tuple of int
        Elements per link, ascending.
    modes : int
    targets : tuple of float
        Relative errors for which the elements needed are reported.
    fit_floor : float
        Errors below this are round-off of the reference or the solver, left out of the fit
        (and so are those within :data:`NOISE_MARGIN` of the noise a solver states).
    fit_ceiling : float
        Errors above this are pre-asymptotic, left out of the fit.
    """

    variants: tuple[Variant, ...]
    solvers: tuple[str, ...] = ("fem", "exudyn")
    theories: tuple[Theory, ...] = ("timoshenko", "euler-bernoulli")
    elements: tuple[int, ...] = (2, 4, 8, 16, 32, 64, 128, 256)
    modes: int = 10
    targets: tuple[float, ...] = (1e-3, 1e-6)
    fit_floor: float = 1e-10
    fit_ceiling: float = 1e-2


@dataclass(frozen=True)
class ConvergenceData:
    """What :func:`convergence` returns.

    Attributes
    ----------
    spec : ConvergenceSpec
    errors : ndarray, shape (n_variants, n_solvers, n_theories, n_elements, modes)
        |f - f_exact| / f_exact mode by mode in frequency order (NaN on failure).
    slopes : ndarray, shape (n_variants, n_solvers, n_theories, modes)
        Fitted d log(error) / d log(elements) over the asymptotic range (NaN if fewer than
        three points lie in it).
    needed : ndarray, shape (n_variants, n_solvers, n_theories, n_targets, modes)
        Smallest tested elements per link from which on the error stays at or below each
        target (NaN if never).
    exact_hz : ndarray, shape (n_variants, n_theories, modes)
    failures : tuple of Failure
    solve_time_s : float
    """

    spec: ConvergenceSpec
    errors: np.ndarray
    slopes: np.ndarray
    needed: np.ndarray
    exact_hz: np.ndarray
    failures: tuple[Failure, ...]
    solve_time_s: float


def fit_slopes(
    elements: np.ndarray,
    errors: np.ndarray,
    *,
    floor: float,
    ceiling: float,
    min_local_order: float = 1.0,
    min_span: float = 100.0,
) -> np.ndarray:
    """Least-squares slope of log(error) against log(elements) over the asymptotic range.

    The asymptotic range of a column is its longest run of consecutive meshes (the earliest
    of equally long ones) whose errors lie in (floor, ceiling] and fall from each mesh to the
    next at a local order of at least ``min_local_order``: coarser meshes are
    pre-asymptotic (above ``ceiling``), finer ones may reach the round-off plateau of the
    solver, where the error stops falling or scatters. A column whose range has fewer than
    three meshes, or whose errors span less than a factor ``min_span`` over it, gets NaN:
    there is nothing to fit (typically a mode already at round-off on the coarsest mesh).

    Parameters
    ----------
    elements : ndarray, shape (k,)
    errors : ndarray, shape (k, c)
    floor : float or ndarray, shape (k, c)
        Per mesh and column where an array (the round-off a solver states for each).
    ceiling : float
    min_local_order : float
    min_span : float

    Returns
    -------
    ndarray, shape (c,)
    """
    x1 = np.log(np.asarray(elements, dtype=float))
    e = np.asarray(errors, dtype=float)
    k = len(x1)
    x = x1[:, None]
    inside = np.isfinite(e) & (e > floor) & (e <= ceiling)
    y = np.log(np.where(inside, e, 1.0))
    if k < 2:
        return np.full(e.shape[1], np.nan)
    local = np.diff(y, axis=0) / np.diff(x, axis=0)
    step_ok = inside[:-1] & inside[1:] & (local <= -min_local_order)
    # length of the run of good steps ending at each step
    steps = np.arange(k - 1)[:, None]
    last_bad = np.maximum.accumulate(np.where(step_ok, -1, steps), axis=0)
    run = steps - last_bad
    end = np.argmax(run, axis=0)  # first longest run
    length = run[end, np.arange(e.shape[1])]
    first_point = end - length + 1
    points = np.arange(k)[:, None]
    use = (points >= first_point) & (points <= end + 1) & (length > 0)
    w = use.astype(float)
    n = w.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = (w * x).sum(axis=0) / n
        ym = (w * y).sum(axis=0) / n
        sxy = (w * (x - xm) * (y - ym)).sum(axis=0)
        sxx = (w * (x - xm) ** 2).sum(axis=0)
        slope = sxy / sxx
        span = np.exp(np.where(use, y, -np.inf).max(axis=0) - np.where(use, y, np.inf).min(axis=0))
    return np.where((n >= 3) & (span >= min_span), slope, np.nan)


def rounding_noise(outcome: Outcome, modes: int) -> np.ndarray:
    """The relative rounding noise a solver states for each frequency
    (``details["frequency_noise"]``), padded with 0 to ``modes``: 0 where none is stated (fem,
    a failure) or where it is undefined (NaN: a rigid-body mode)."""
    out = np.zeros(modes)
    if isinstance(outcome, ModalResult):
        stated = np.asarray(outcome.details.get("frequency_noise", ()), dtype=float)[:modes]
        out[: stated.size] = np.nan_to_num(stated, nan=0.0)
    return out


def elements_needed(elements: np.ndarray, errors: np.ndarray, target: float) -> np.ndarray:
    """Smallest tested mesh from which on every error is <= ``target``, column by column.

    Parameters
    ----------
    elements : ndarray, shape (k,)
    errors : ndarray, shape (k, c)
    target : float

    Returns
    -------
    ndarray, shape (c,)
        NaN where even the finest mesh misses the target.
    """
    ok = np.nan_to_num(np.asarray(errors, dtype=float), nan=np.inf) <= target
    # from mesh j on all finer meshes are within target
    tail_ok = np.flip(np.logical_and.accumulate(np.flip(ok, axis=0), axis=0), axis=0)
    first = np.argmax(tail_ok, axis=0)
    found = tail_ok.any(axis=0)
    return np.where(found, np.asarray(elements, dtype=float)[first], np.nan)


def convergence(spec: ConvergenceSpec, *, run: Runner | None = None) -> ConvergenceData:
    """Relative frequency errors of fem and exudyn against the exact solution, by mesh.

    Parameters
    ----------
    spec : ConvergenceSpec
    run : Runner, optional

    Returns
    -------
    ConvergenceData
    """
    run = run or serial_runner()
    nv, ns, nth, ne = (
        len(spec.variants),
        len(spec.solvers),
        len(spec.theories),
        len(spec.elements),
    )
    ref_tasks = [
        SolveTask(v.manipulator, "analytic", th, spec.modes)
        for v in spec.variants
        for th in spec.theories
    ]
    mesh_tasks = [
        SolveTask(v.manipulator, s, th, spec.modes, n)
        for v in spec.variants
        for s in spec.solvers
        for th in spec.theories
        for n in spec.elements
    ]
    outcomes = run(ref_tasks + mesh_tasks)
    refs, meshes = outcomes[: len(ref_tasks)], outcomes[len(ref_tasks) :]
    exact = np.array([frequencies(o, spec.modes) for o in refs]).reshape(nv, nth, spec.modes)
    shape = (nv, ns, nth, ne, spec.modes)
    noise = np.array([rounding_noise(o, spec.modes) for o in meshes]).reshape(shape)
    f = np.array([frequencies(o, spec.modes) for o in meshes]).reshape(shape)
    ex = exact[:, None, :, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        err = np.where(ex == 0.0, np.abs(f - ex), np.abs(f - ex) / ex)
    el = np.asarray(spec.elements, dtype=float)

    def columns(a: np.ndarray) -> np.ndarray:
        # the mesh axis first, the rest flattened into columns for the vectorised fits
        return np.moveaxis(a, 3, 0).reshape(ne, -1)

    cols = columns(err)
    floor = np.maximum(spec.fit_floor, NOISE_MARGIN * columns(noise))
    slopes = fit_slopes(el, cols, floor=floor, ceiling=spec.fit_ceiling)
    needed = np.stack([elements_needed(el, cols, t) for t in spec.targets])
    return ConvergenceData(
        spec=spec,
        errors=err,
        slopes=slopes.reshape(nv, ns, nth, spec.modes),
        needed=np.moveaxis(needed.reshape(len(spec.targets), nv, ns, nth, spec.modes), 0, 3),
        exact_hz=exact,
        failures=failures(outcomes),
        solve_time_s=elapsed(meshes),
    )


def tables(data: ConvergenceData) -> list[Table]:
    """Fitted orders and elements needed (shown), every error (data)."""
    s = data.spec
    rows: list[tuple[Cell, ...]] = []
    err_rows: list[tuple[Cell, ...]] = []
    for iv, v in enumerate(s.variants):
        for i_s, solver in enumerate(s.solvers):
            for ith, th in enumerate(s.theories):
                sl = -data.slopes[iv, i_s, ith]
                fin = sl[np.isfinite(sl)]
                need = data.needed[iv, i_s, ith]  # (targets, modes)
                row: list[Cell] = [
                    v.label,
                    solver,
                    th,
                    cell(fin.min()) if fin.size else math.nan,
                    cell(np.median(fin)) if fin.size else math.nan,
                    cell(fin.max()) if fin.size else math.nan,
                ]
                for it in range(len(s.targets)):
                    n = need[it]
                    row.append(cell(np.max(n)) if np.isfinite(n).all() else math.nan)
                rows.append(tuple(row))
                for ie, n_el in enumerate(s.elements):
                    err_rows.append(
                        (
                            v.label,
                            solver,
                            th,
                            n_el,
                            *(cell(e) for e in data.errors[iv, i_s, ith, ie]),
                        )
                    )
    target_cols = tuple(f"elements/link for {t:g} (all modes)" for t in s.targets)
    return [
        Table(
            key="convergence_orders",
            title="Convergence orders and elements needed",
            columns=(
                "case",
                "solver",
                "theory",
                "min order",
                "median order",
                "max order",
                *target_cols,
            ),
            rows=tuple(rows),
            formats=("", "", "", ".2f", ".2f", ".2f", *("g" for _ in target_cols)),
            caption="Order = -d log(error) / d log(elements), fitted per mode over its "
            "asymptotic range (the longest run of meshes with errors in "
            f"({s.fit_floor:g}, {s.fit_ceiling:g}] that fall at a local order >= 1: coarser "
            "meshes are pre-asymptotic, finer ones may sit on the solver's round-off plateau) "
            f"on {', '.join(map(str, s.elements))} elements per link; modes without such a "
            "range are left out of min/median/max. Elements needed: the smallest tested mesh "
            f"from which on all of the first {s.modes} frequencies stay within the target "
            "(– if none).",
        ),
        Table(
            key="convergence_errors",
            title="Relative frequency errors by mesh",
            columns=(
                "case",
                "solver",
                "theory",
                "elements/link",
                *(f"mode {k + 1}" for k in range(s.modes)),
            ),
            rows=tuple(err_rows),
            formats=("", "", "", "d", *(".2e" for _ in range(s.modes))),
            caption="|f - f_exact| / f_exact, mode by mode in frequency order.",
            show=False,
        ),
    ]


def plot(data: ConvergenceData, variant: int = 0) -> Figure:
    """Relative error against elements per link, one panel per solver and theory."""
    s = data.spec
    ns, nth = len(s.solvers), len(s.theories)
    fig = plotting.new_figure(4.2 * nth, 3.3 * ns)
    axes = fig.subplots(ns, nth, squeeze=False, sharex=True)
    n = np.asarray(s.elements, dtype=float)
    for i_s, solver in enumerate(s.solvers):
        for ith, th in enumerate(s.theories):
            ax = axes[i_s, ith]
            err = data.errors[variant, i_s, ith]
            for k in range(s.modes):
                e = np.where(err[:, k] > 0, err[:, k], np.nan)
                ax.plot(
                    n, e, marker="o", ms=3, lw=1, color=plotting.COLOURS[k % 10], label=f"{k + 1}"
                )
            for t in s.targets:
                ax.axhline(t, color="0.5", ls=":", lw=0.8)
            sl = -data.slopes[variant, i_s, ith]
            fin = sl[np.isfinite(sl)]
            order = f"fitted order {np.min(fin):.2f} ... {np.max(fin):.2f}" if fin.size else ""
            plotting.log_scales(ax, x=True, base_x=2)
            ax.grid(True, which="both", alpha=0.3)
            ax.set_title(f"{solver}, {th}\n{order}", fontsize=9)
            if ith == 0:
                ax.set_ylabel("|f - f_exact| / f_exact")
            if i_s == ns - 1:
                ax.set_xlabel("elements per link")
    axes[0, -1].legend(title="mode", fontsize=7, title_fontsize=7, ncol=2, loc="lower left")
    fig.suptitle(f"Convergence: {s.variants[variant].label}", fontsize=10)
    return fig


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> ConvergenceSpec:
    """The ``[convergence]`` table of a study file."""
    base = r.case(t, KEY)
    raw = t.get("variants", [{}])
    if not isinstance(raw, list) or not raw:
        raise r.fail(f"{KEY}.variants", repr(raw), "a list of {thickening, posture} tables")
    variants = []
    for i, v in enumerate(raw):
        key = f"{KEY}.variants[{i}]"
        if not isinstance(v, Mapping) or any(k not in ("thickening", "posture") for k in v):
            raise r.fail(key, repr(v), "a table with keys thickening, posture")
        thickening = r.number(v, "thickening", key, 1.0, above=0.0)
        default = list(base.angles_deg[1:])
        posture = r.posture(v.get("posture", default), f"{key}.posture", base)
        variants.append(make_variant(base, thickening, posture))
    elements = r.integers(t, "elements", KEY, (2, 4, 8, 16, 32, 64, 128), 1)
    if list(elements) != sorted(set(elements)):
        raise r.fail(f"{KEY}.elements", repr(list(elements)), "ascending distinct integers >= 1")
    fit_floor = r.number(t, "fit_floor", KEY, 1e-10, above=0.0)
    return ConvergenceSpec(
        variants=tuple(variants),
        solvers=r.choices(t, "solvers", KEY, MESHED, MESHED),
        theories=r.choices(t, "theories", KEY, THEORIES, ("timoshenko", "euler-bernoulli")),
        elements=tuple(elements),
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
        targets=r.numbers(t, "targets", KEY, [1e-3, 1e-6], above=0.0),
        fit_floor=fit_floor,
        fit_ceiling=r.number(t, "fit_ceiling", KEY, 1e-2, above=fit_floor),
    )


def planned(spec: ConvergenceSpec) -> int:
    """Solves asked for."""
    nv, nth = len(spec.variants), len(spec.theories)
    return nv * nth * (1 + len(spec.solvers) * len(spec.elements))


def checks(data: ConvergenceData) -> list[Check]:
    """The fitted convergence order of every mode, per solver (its theories together)."""
    s = data.spec
    out = []
    for i_s, solver in enumerate(s.solvers):
        values = []
        for iv, v in enumerate(s.variants):
            for ith, th in enumerate(s.theories):
                for k in range(s.modes):
                    values.append(
                        (-float(data.slopes[iv, i_s, ith, k]), f"{v.label}, {th}, mode {k + 1}")
                    )
        fails = explain(f for f in data.failures if f.task.solver in (solver, "analytic"))
        order, where, n = worst(values, largest=False)
        missing = len(values) - n
        note = (
            f"{missing} of {len(values)} mode fits have no asymptotic range (the error is at "
            "the solver's round-off from the coarsest meshes on, or falls over fewer than "
            "three meshes) and are left out."
            if missing
            else ""
        )
        out.append(
            Check(
                study=KEY,
                name=f"{solver} converges to the exact frequencies ({', '.join(s.theories)})",
                quantity="min over modes of the fitted order -d log(error) / d log(elements)",
                sense=">=",
                tolerance=MIN_ORDER.get(solver, 1.0),
                reason=REASONS.get(f"{solver}_order", "")
                + f"; fitted over each mode's asymptotic range: the longest run of meshes "
                f"with errors in ({s.fit_floor:g}, {s.fit_ceiling:g}] falling at a local "
                "order >= 1",
                value=order,
                worst_case=where,
                compared=n,
                failures=fails,
                exceptions=note,
            )
        )
    return out


def section(data: ConvergenceData, checks_: Sequence[Check]) -> SectionPlan:
    """Text, tables and figures of the study."""
    s = data.spec
    return SectionPlan(
        text=f"Relative error of the first {s.modes} frequencies of {', '.join(s.solvers)} "
        f"against the exact solution, on {', '.join(map(str, s.elements))} elements per "
        f"link, theories {', '.join(s.theories)}; fitted orders, and the mesh from which on "
        f"every one of them stays within {', '.join(f'{t:g}' for t in s.targets)}.",
        tables=tuple(tables(data)),
        figures=tuple(
            FigurePlan(
                f"convergence_{iv}",
                f"Convergence: {v.label}",
                "Relative error of each mode against elements per link; dotted lines: the "
                "targets of the elements-needed table.",
                functools.partial(plot, data, iv),
            )
            for iv, v in enumerate(s.variants)
        ),
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="validation",
    order=90,
    keys=(
        "case",
        "variants",
        "solvers",
        "theories",
        "elements",
        "modes",
        "targets",
        "fit_floor",
        "fit_ceiling",
    ),
    parse=parse,
    run=lambda spec, run=None: convergence(spec, run=run),
    planned=planned,
    checks=checks,
    section=section,
)
