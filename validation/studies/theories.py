"""Theories compared: one case at several thickenings and postures, its exact frequencies in
every theory, and the difference of each from the first (the paper's Tables 2-6).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexmodes.model import THEORIES, Manipulator, Theory
from validation import plotting
from validation.checks import ORDERED_THEORIES, Check, order_check
from validation.compare import delta_percent
from validation.runner import Failure, Outcome, Runner, SolveTask, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import (
    StudyReader,
    Variant,
    elapsed,
    failures,
    frequencies,
    make_variant,
    postures_text,
    slenderness,
)
from validation.tables import Table, cell

KEY = "theories"
TITLE = "Theories compared"
SHORT = {"timoshenko": "T", "euler-bernoulli": "EB", "inextensible": "inext"}


@dataclass(frozen=True)
class TheoriesSpec:
    """The paper's Tables 2-6: one case at several thickenings and postures, three theories.

    Attributes
    ----------
    base : Manipulator
    thickenings : tuple of float
    postures : tuple of tuple of float
        Each (theta_2, ..., theta_n) in degrees.
    theories : tuple of str
        The first is the reference of Delta%.
    modes : int
    """

    base: Manipulator
    thickenings: tuple[float, ...]
    postures: tuple[tuple[float, ...], ...]
    theories: tuple[Theory, ...] = ("timoshenko", "euler-bernoulli", "inextensible")
    modes: int = 10

    def variants(self) -> list[Variant]:
        """Every (thickening, posture), thickening-major."""
        return [make_variant(self.base, t, p) for t in self.thickenings for p in self.postures]


@dataclass(frozen=True)
class TheoriesData:
    """What :func:`theories_compared` returns.

    Attributes
    ----------
    spec : TheoriesSpec
    frequencies_hz : ndarray, shape (n_thickenings, n_postures, n_theories, modes)
    delta_percent : ndarray, same shape
        100 (f_theory - f_ref) / f_ref, mode by mode in frequency order (the paper's
        convention), the reference being ``spec.theories[0]`` (whose entries are 0).
    slenderness : ndarray, shape (n_thickenings, 2)
        L1 / h and LT / h of each thickening.
    results : dict
        (i_thickening, i_posture, theory) -> outcome.
    failures : tuple of Failure
    solve_time_s : float
        Sum of the solvers' own wall times, s.
    """

    spec: TheoriesSpec
    frequencies_hz: np.ndarray
    delta_percent: np.ndarray
    slenderness: np.ndarray
    results: dict[tuple[int, int, str], Outcome]
    failures: tuple[Failure, ...]
    solve_time_s: float


def theories_compared(spec: TheoriesSpec, *, run: Runner | None = None) -> TheoriesData:
    """The first ``modes`` frequencies of every variant in every theory, and their Delta%.

    Parameters
    ----------
    spec : TheoriesSpec
    run : Runner, optional
        Default: solve serially in this process.

    Returns
    -------
    TheoriesData
    """
    run = run or serial_runner()
    nt, np_, nth = len(spec.thickenings), len(spec.postures), len(spec.theories)
    keys = [(it, ip, th) for it in range(nt) for ip in range(np_) for th in spec.theories]
    variants = spec.variants()
    tasks = [
        SolveTask(variants[it * np_ + ip].manipulator, "analytic", th, spec.modes)
        for it, ip, th in keys
    ]
    outcomes = run(tasks)
    f = np.array([frequencies(o, spec.modes) for o in outcomes]).reshape(nt, np_, nth, spec.modes)
    delta = delta_percent(f, f[:, :, :1, :])
    slender = slenderness(variants, np_)
    return TheoriesData(
        spec=spec,
        frequencies_hz=f,
        delta_percent=delta,
        slenderness=slender,
        results=dict(zip(keys, outcomes, strict=True)),
        failures=failures(outcomes),
        solve_time_s=elapsed(outcomes),
    )


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> TheoriesSpec:
    """The ``[theories]`` table of a study file."""
    base = r.case(t, KEY)
    return TheoriesSpec(
        base=base,
        thickenings=r.numbers(t, "thickenings", KEY, [1.0], above=0.0),
        postures=r.postures(t, KEY, base),
        theories=r.choices(t, "theories", KEY, THEORIES, THEORIES),
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
    )


def planned(spec: TheoriesSpec) -> int:
    """Exact solves asked for."""
    return len(spec.thickenings) * len(spec.postures) * len(spec.theories)


def checks(data: TheoriesData) -> list[Check]:
    """Timoshenko <= Euler-Bernoulli <= inextensible, mode by mode (min-max theorem)."""
    s = data.spec
    out = []
    variants = s.variants()
    for low, high in ORDERED_THEORIES:
        if low not in s.theories or high not in s.theories:
            continue
        il, ih = s.theories.index(low), s.theories.index(high)
        fl, fh = data.frequencies_hz[:, :, il, :], data.frequencies_hz[:, :, ih, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            excess = (fl - fh) / fh
        values = [
            (float(excess[it, ip, k]), f"{variants[it * len(s.postures) + ip].label}, mode {k + 1}")
            for it, ip, k in np.ndindex(*excess.shape)
        ]
        out.append(
            order_check(study=KEY, low=low, high=high, excess=values, failures=data.failures)
        )
    return out


def tables(data: TheoriesData) -> list[Table]:
    """The largest differences, one table per thickening (shown) and every frequency (data).

    A shown table has, per posture, the reference theory's frequency and the Delta% of each
    other theory, so that it fits a screen; every frequency is in the data table.
    """
    s = data.spec
    ref = s.theories[0]
    others = s.theories[1:]
    out = [_max_delta_table(data)]
    all_rows = []
    for it, t in enumerate(s.thickenings):
        columns: list[str] = ["mode"]
        formats: list[str] = ["d"]
        for p in s.postures:
            ang = ",".join(f"{a:g}" for a in p)
            columns.append(f"f {SHORT.get(ref, ref)} ({ang}) Hz")
            formats.append(".6g")
            for th in others:
                columns.append(f"Δ% {SHORT.get(th, th)} ({ang})")
                formats.append(".3g")
        rows = []
        for k in range(s.modes):
            row: list = [k + 1]
            for ip, p in enumerate(s.postures):
                row.append(cell(data.frequencies_hz[it, ip, 0, k]))
                for ith in range(1, len(s.theories)):
                    row.append(cell(data.delta_percent[it, ip, ith, k]))
                for ith, th in enumerate(s.theories):
                    all_rows.append(
                        (
                            t,
                            ",".join(f"{a:g}" for a in p),
                            th,
                            k + 1,
                            cell(data.frequencies_hz[it, ip, ith, k]),
                            cell(data.delta_percent[it, ip, ith, k]),
                        )
                    )
            rows.append(tuple(row))
        l1h, lth = data.slenderness[it]
        out.append(
            Table(
                key=f"theories_x{t:g}",
                title=f"Thickening x{t:g}: L1/h = {l1h:.4g}, LT/h = {lth:.4g}",
                columns=tuple(columns),
                rows=tuple(rows),
                formats=tuple(formats),
                caption=f"First {s.modes} exact frequencies of {ref} per posture (theta_2 ... "
                f"in degrees); Δ% = 100 (f - f_{SHORT.get(ref, ref)}) / "
                f"f_{SHORT.get(ref, ref)}, mode by mode in frequency order as in the paper.",
            )
        )
    out.append(
        Table(
            key="theories_all",
            title="Every exact frequency of every theory",
            columns=("thickening", "posture", "theory", "mode", "f Hz", f"Δ% against {ref}"),
            rows=tuple(all_rows),
            formats=("g", "", "", "d", ".10g", ".4g"),
            show=False,
        )
    )
    return out


def _max_delta_table(data: TheoriesData) -> Table:
    s = data.spec
    columns = ["thickening", "L1/h", "LT/h"]
    formats = ["g", ".4g", ".4g"]
    for p in s.postures:
        ang = ",".join(f"{a:g}" for a in p)
        for th in s.theories[1:]:
            columns.append(f"max |Δ%| {SHORT.get(th, th)} ({ang})")
            formats.append(".3g")
    rows = []
    for it, t in enumerate(s.thickenings):
        row: list = [t, cell(data.slenderness[it, 0]), cell(data.slenderness[it, 1])]
        for ip in range(len(s.postures)):
            for ith in range(1, len(s.theories)):
                d = np.abs(data.delta_percent[it, ip, ith])
                row.append(cell(np.nanmax(d)) if np.isfinite(d).any() else math.nan)
        rows.append(tuple(row))
    return Table(
        key="theories_max_delta",
        title=f"Largest difference of each theory from {s.theories[0]}",
        columns=tuple(columns),
        rows=tuple(rows),
        formats=tuple(formats),
        caption=f"Over the first {s.modes} modes, mode by mode in frequency order.",
    )


def plot(data: TheoriesData):
    """|Delta%| of each theory against the reference, by slenderness, one panel a posture.

    Rows: the non-reference theories; columns: postures; one line per mode.
    """
    s = data.spec
    others = s.theories[1:]
    rows, cols = max(len(others), 1), len(s.postures)
    fig = plotting.new_figure(3.6 * cols, 3.0 * rows)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    x = data.slenderness[:, 0]
    for r, th in enumerate(others):
        ith = s.theories.index(th)
        for c, p in enumerate(s.postures):
            ax = axes[r, c]
            for k in range(s.modes):
                y = np.abs(data.delta_percent[:, c, ith, k])
                y = np.where(y > 0, y, np.nan)
                ax.plot(
                    x, y, marker="o", ms=3, lw=1, color=plotting.COLOURS[k % 10], label=f"{k + 1}"
                )
            plotting.log_scales(ax, x=len(x) > 1)
            ax.grid(True, which="both", alpha=0.3)
            ax.set_title(f"{th} vs {s.theories[0]}, θ = ({plotting.posture_text(p)})", fontsize=9)
            if c == 0:
                ax.set_ylabel("|Δ%|")
            if r == rows - 1:
                ax.set_xlabel("L1 / h")
    axes[0, -1].legend(title="mode", fontsize=7, title_fontsize=7, ncol=2, loc="lower left")
    return fig


def section(data: TheoriesData, checks_: Sequence[Check]) -> SectionPlan:
    """Text, tables and figure of the study."""
    s = data.spec
    figures: tuple[FigurePlan, ...] = ()
    if len(s.theories) > 1:
        figures = (
            FigurePlan(
                "theories_delta",
                f"Differences from {s.theories[0]} against slenderness",
                f"|Δ%| of each theory against {s.theories[0]}, mode by mode, against L1/h.",
                lambda: plot(data),
            ),
        )
    thick = ", ".join(f"{t:g}" for t in s.thickenings)
    return SectionPlan(
        text=f"{s.base.name} with every link's in-plane thickness multiplied by {thick} "
        f"(joint bodies unchanged), in the postures theta_2 ... = {postures_text(s.postures)} "
        f"degrees: the first {s.modes} exact frequencies in each theory "
        f"({', '.join(s.theories)}), and the difference of each from {s.theories[0]}.",
        tables=tuple(tables(data)),
        figures=figures,
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=20,
    keys=("case", "thickenings", "postures", "theories", "modes"),
    parse=parse,
    run=lambda spec, run=None: theories_compared(spec, run=run),
    planned=planned,
    checks=checks,
    section=lambda data, c: section(data, c),
)
