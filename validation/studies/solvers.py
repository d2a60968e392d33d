"""Solvers compared: the exact solver against fem, exudyn and its other method, on every
variant of other studies of the same file, mode by mode after pairing by MAC.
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
from flexmodes.results import SOLVERS, ModalResult
from flexmodes.solvers import METHODS
from validation import plotting
from validation.checks import Check, pairing_checks
from validation.compare import ModePairing, pair_modes
from validation.runner import Failure, Outcome, Runner, SolveTask, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import StudyReader, Variant, elapsed, failures, file_key
from validation.tables import Table, cell

KEY = "solvers"
TITLE = "Solvers compared"
#: Studies whose variants may be compared (each has a ``variants()`` method).
SOURCES = ("theories", "arm")
_CANDIDATE_KEYS = ("solver", "theories", "method", "elements", "note")


@dataclass(frozen=True)
class Candidate:
    """A solver (and method or mesh) compared with the exact reference.

    Attributes
    ----------
    solver : str
    theories : tuple of str
        Theories it is compared in.
    method : str or None
        Exact method (``analytic`` only).
    elements : int or None
        Elements per link; ``None`` is the solver's default mesh.
    note : str
        Why some theory is left out, or anything a reader should know.
    """

    solver: str
    theories: tuple[Theory, ...]
    method: str | None = None
    elements: int | None = None
    note: str = ""

    @property
    def label(self) -> str:
        """``fem``, ``exudyn``, ``analytic/paper``, or with a mesh ``fem (16/link)``."""
        name = self.solver if self.method is None else f"{self.solver}/{self.method}"
        return name if self.elements is None else f"{name} ({self.elements}/link)"


@dataclass(frozen=True)
class SolversSpec:
    """Every variant solved exactly and by each candidate, compared mode by mode.

    Attributes
    ----------
    variants : tuple of Variant
    candidates : tuple of Candidate
    modes : int
    sources : tuple of str
        The studies the variants come from.
    """

    variants: tuple[Variant, ...]
    candidates: tuple[Candidate, ...]
    modes: int = 10
    sources: tuple[str, ...] = ()


@dataclass(frozen=True)
class Comparison:
    """One candidate against the exact solution on one variant in one theory.

    Attributes
    ----------
    variant_index : int
    candidate : Candidate
    theory : str
    reference : Outcome
    outcome : Outcome
    pairing : ModePairing or None
        ``None`` when either solve failed.
    """

    variant_index: int
    candidate: Candidate
    theory: Theory
    reference: Outcome
    outcome: Outcome
    pairing: ModePairing | None

    @property
    def failure(self) -> Failure | None:
        """The failure of the reference or the candidate, if any."""
        for o in (self.reference, self.outcome):
            if isinstance(o, Failure):
                return o
        return None

    @property
    def max_rel_error(self) -> float:
        """max |f_c - f_exact| / f_exact over paired modes (0 Hz pairs count as 0)."""
        if self.pairing is None:
            return math.nan
        return self.pairing.max_abs_delta_percent / 100.0

    @property
    def worst_mode(self) -> int | None:
        """1-based exact mode with the largest |Delta%|."""
        if self.pairing is None or not self.pairing.n_pairs:
            return None
        d = np.abs(np.nan_to_num(self.pairing.delta_percent, nan=np.inf))
        return int(self.pairing.index_b[int(np.argmax(d))]) + 1


@dataclass(frozen=True)
class SolversData:
    """What :func:`solvers_compared` returns.

    Attributes
    ----------
    spec : SolversSpec
    comparisons : tuple of Comparison
        Variant-major, then candidate, then theory.
    failures : tuple of Failure
    solve_time_s : float
    """

    spec: SolversSpec
    comparisons: tuple[Comparison, ...]
    failures: tuple[Failure, ...]
    solve_time_s: float


def solvers_compared(spec: SolversSpec, *, run: Runner | None = None) -> SolversData:
    """Compare every candidate with the exact solver (default method) on every variant.

    The reference is ``analytic`` with its default method; modes are paired by MAC
    (:func:`validation.compare.pair_modes`) and Delta% is taken against the exact frequency.

    Parameters
    ----------
    spec : SolversSpec
    run : Runner, optional

    Returns
    -------
    SolversData
    """
    run = run or serial_runner()
    combos = [
        (iv, c, th)
        for iv in range(len(spec.variants))
        for c in spec.candidates
        for th in c.theories
    ]
    ref_tasks = [
        SolveTask(spec.variants[iv].manipulator, "analytic", th, spec.modes) for iv, _, th in combos
    ]
    cand_tasks = [
        SolveTask(spec.variants[iv].manipulator, c.solver, th, spec.modes, c.elements, c.method)
        for iv, c, th in combos
    ]
    outcomes = run(ref_tasks + cand_tasks)
    refs, cands = outcomes[: len(combos)], outcomes[len(combos) :]
    comparisons = []
    for (iv, c, th), ref, out in zip(combos, refs, cands, strict=True):
        pairing = None
        if isinstance(ref, ModalResult) and isinstance(out, ModalResult):
            pairing = pair_modes(out, ref)
        comparisons.append(Comparison(iv, c, th, ref, out, pairing))
    return SolversData(
        spec=spec,
        comparisons=tuple(comparisons),
        failures=failures(refs + cands),
        solve_time_s=elapsed(cands),
    )


def _summary_row(cand: Candidate, theory: Theory, comps: list[Comparison], variants) -> tuple:
    """The worst case of one candidate in one theory over its comparisons ``comps``."""
    errs = [(c.max_rel_error, c) for c in comps if c.pairing is not None]
    n_fail = sum(c.failure is not None for c in comps)
    if not errs:
        return (cand.label, theory, len(comps), n_fail, math.nan, "-", math.nan, "-", 0)
    macs = [(c.pairing.min_mac, c) for c in comps if c.pairing is not None]
    e, ce = max(errs, key=lambda x: x[0])
    m, cm = min(macs, key=lambda x: x[0])
    return (
        cand.label,
        theory,
        len(comps),
        n_fail,
        e,
        f"{variants[ce.variant_index].label}, mode {ce.worst_mode}",
        m,
        variants[cm.variant_index].label,
        sum(c.pairing is not None and not c.pairing.in_order for _, c in errs),
    )


def _detail_row(c: Comparison, variants) -> tuple:
    """One comparison: its case, worst error, smallest MAC, pairing and failure."""
    v = variants[c.variant_index]
    p = c.pairing
    return (
        v.label,
        v.thickening,
        ",".join(f"{a:g}" for a in v.angles_deg),
        c.theory,
        c.candidate.label,
        c.max_rel_error,
        c.worst_mode,
        p.min_mac if p is not None else math.nan,
        bool(p.in_order) if p is not None else None,
        int(p.weak.sum()) if p is not None else None,
        c.outcome.elapsed_s,
        c.failure.message if c.failure is not None else "",
    )


def _mode_rows(c: Comparison, variants) -> list[tuple]:
    """Every mode pair of one comparison (none when a solve failed)."""
    p = c.pairing
    if p is None:
        return []
    v = variants[c.variant_index]
    return [
        (
            v.label,
            c.theory,
            c.candidate.label,
            int(p.index_b[k]) + 1,
            int(p.index_a[k]) + 1,
            cell(p.frequency_b_hz[k]),
            cell(p.frequency_a_hz[k]),
            cell(p.delta_percent[k]),
            cell(p.mac_paired[k]),
            bool(p.degenerate[k]),
        )
        for k in range(p.n_pairs)
    ]


def _summary_table(rows: list[tuple]) -> Table:
    return Table(
        key="solvers_summary",
        title="Each solver against the exact solution: worst cases",
        columns=(
            "solver",
            "theory",
            "cases",
            "failed",
            "max |Δf|/f",
            "where",
            "min MAC",
            "where (MAC)",
            "cases paired out of order",
        ),
        rows=tuple(rows),
        formats=("", "", "d", "d", "rel", "", ".7f", "", "d"),
        caption="Over every case and posture of the studies named in the text, the first "
        "modes paired by MAC; the exact solver (dynamic stiffness) is the reference.",
    )


def _cases_table(rows: list[tuple]) -> Table:
    return Table(
        key="solvers_cases",
        title="Every comparison",
        columns=(
            "case",
            "thickening",
            "posture",
            "theory",
            "solver",
            "max |Δf|/f",
            "worst exact mode",
            "min MAC",
            "paired in order",
            "weak pairs",
            "solve time s",
            "failure",
        ),
        rows=tuple(rows),
        formats=("", "g", "", "", "", ".2e", "g", ".7f", "", "g", ".3g", ""),
        show=False,
    )


def _modes_table(rows: list[tuple]) -> Table:
    return Table(
        key="solvers_modes",
        title="Every paired mode",
        columns=(
            "case",
            "theory",
            "solver",
            "exact mode",
            "solver mode",
            "f exact Hz",
            "f solver Hz",
            "Δ%",
            "MAC",
            "repeated root",
        ),
        rows=tuple(rows),
        formats=("", "", "", "d", "d", ".10g", ".10g", ".3e", ".8f", ""),
        show=False,
    )


def tables(data: SolversData) -> list[Table]:
    """Worst cases per candidate and theory (shown) and every comparison (data)."""
    variants = data.spec.variants
    summary_rows, detail_rows, mode_rows = [], [], []
    for cand in data.spec.candidates:
        for th in cand.theories:
            comps = [c for c in data.comparisons if c.candidate == cand and c.theory == th]
            summary_rows.append(_summary_row(cand, th, comps, variants))
            detail_rows += [_detail_row(c, variants) for c in comps]
            mode_rows += [row for c in comps for row in _mode_rows(c, variants)]
    return [_summary_table(summary_rows), _cases_table(detail_rows), _modes_table(mode_rows)]


def plot(data: SolversData, *, tolerances: Mapping[str, float] | None = None) -> Figure:
    """The largest relative frequency difference from the exact solver, case by case.

    Parameters
    ----------
    data : SolversData
    tolerances : Mapping, optional
        Candidate label -> tolerance, drawn as a dashed line in the candidate's colour.
    """
    cands = [(c, th) for c in data.spec.candidates for th in c.theories]
    fig = plotting.new_figure(12.0, 4.4)
    ax = fig.subplots()
    labels = [v.label for v in data.spec.variants]
    x = np.arange(len(labels))
    for i, (cand, th) in enumerate(cands):
        y = np.full(len(labels), np.nan)
        for comp in data.comparisons:
            if comp.candidate == cand and comp.theory == th:
                y[comp.variant_index] = comp.max_rel_error
        y = np.where(y > 0, y, np.nan)
        ax.plot(
            x + (i - len(cands) / 2) * 0.05,
            y,
            ls="none",
            marker=plotting.MARKERS[i % 10],
            color=plotting.COLOURS[i % 10],
            ms=5,
            label=f"{cand.label}, {th}",
        )
    first_colour: dict[str, str] = {}
    for i, (cand, _) in enumerate(cands):
        first_colour.setdefault(cand.label, plotting.COLOURS[i % 10])
    for label, tol in (tolerances or {}).items():
        if label in first_colour:
            ax.axhline(tol, color=first_colour[label], ls="--", lw=0.9, label=f"{label} tolerance")
    plotting.log_scales(ax)
    ax.set_xticks(x, labels, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("max |f - f_exact| / f_exact")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.set_title("Each solver against the exact solution, every case", fontsize=10)
    return fig


def _candidate(r: StudyReader, c: Any, key: str) -> Candidate:
    if not isinstance(c, Mapping):
        raise r.fail(key, repr(c), "a table")
    for k in c:
        if k not in _CANDIDATE_KEYS:
            raise r.fail(f"{key}.{k}", "an unknown key", "one of " + ", ".join(_CANDIDATE_KEYS))
    solver = r.choice(c, "solver", key, SOLVERS, "")
    method = c.get("method")
    if solver == "analytic":
        method = r.choice(c, "method", key, METHODS, "")
        if method == METHODS[0]:
            raise r.fail(
                f"{key}.method",
                repr(method),
                f"a method other than the reference's ({', '.join(METHODS[1:])})",
            )
    elif method is not None:
        raise r.fail(f"{key}.method", repr(method), "nothing: a method is for analytic only")
    elements = None
    if "elements" in c:
        if solver == "analytic":
            raise r.fail(f"{key}.elements", repr(c["elements"]), "nothing: analytic has no mesh")
        elements = r.integer(c, "elements", key, 1, 1)
    return Candidate(
        solver=solver,
        theories=r.choices(c, "theories", key, THEORIES, THEORIES),
        method=method,
        elements=elements,
        note=r.text(c, "note", key, ""),
    )


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> SolversSpec:
    """The ``[solvers]`` table: ``studies`` to take the variants of, ``[[solvers.candidates]]``."""
    sources = r.choices(t, "studies", KEY, SOURCES, ())
    variants: list[Variant] = []
    for s in sources:
        if s not in ctx.specs:
            raise r.fail(f"{KEY}.studies", repr(s), "a study declared in the same file")
        variants.extend(ctx.specs[s].variants())
    cands = t.get("candidates")
    if not isinstance(cands, list) or not cands:
        raise r.fail(f"{KEY}.candidates", repr(cands), "an array of [[solvers.candidates]]")
    candidates = tuple(_candidate(r, c, f"{KEY}.candidates[{i}]") for i, c in enumerate(cands))
    return SolversSpec(
        variants=tuple(variants),
        candidates=candidates,
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
        sources=sources,
    )


def planned(spec: SolversSpec) -> int:
    """Solves asked for (most are shared with the studies the variants come from)."""
    return 2 * len(spec.variants) * sum(len(c.theories) for c in spec.candidates)


def checks(data: SolversData) -> list[Check]:
    """Each candidate's worst frequency difference and worst MAC against the exact solver."""
    out = []
    variants = data.spec.variants
    for cand in data.spec.candidates:
        comps = [c for c in data.comparisons if c.candidate == cand]
        out.extend(
            pairing_checks(
                study=KEY,
                label=cand.label,
                solver=cand.solver,
                method=cand.method,
                pairings=[
                    (f"{variants[c.variant_index].label}, {c.theory}", c.pairing)
                    for c in comps
                    if c.pairing is not None
                ],
                failures=[c.failure for c in comps if c.failure is not None],
                scope=", ".join(cand.theories),
                exceptions=cand.note,
            )
        )
    return out


def section(data: SolversData, checks_: Sequence[Check]) -> SectionPlan:
    """Text, tables and figures of the study."""
    tolerances = {
        c.name.split(" frequencies")[0]: c.tolerance
        for c in checks_
        if " frequencies match" in c.name
    }
    figs = [
        FigurePlan(
            "solvers_errors",
            "Largest frequency difference, case by case",
            "max |f - f_exact| / f_exact over the paired modes of each case; dashed: the "
            "tolerance of each solver.",
            lambda: plot(data, tolerances=tolerances),
        )
    ]
    for cand in data.spec.candidates:
        comps = [c for c in data.comparisons if c.candidate == cand and c.pairing is not None]
        if not comps:
            continue
        worst = min(comps, key=lambda c: math.inf if c.pairing is None else c.pairing.min_mac)
        # a pairing exists only between two solves that both succeeded
        assert isinstance(worst.outcome, ModalResult) and isinstance(worst.reference, ModalResult)
        v = data.spec.variants[worst.variant_index]
        figs.append(
            FigurePlan(
                f"solvers_mac_{file_key(cand.label)}",
                f"MAC of {cand.label} against the exact modes, its worst case",
                f"{v.label}, {worst.theory}: the case with the lowest paired MAC.",
                functools.partial(
                    plotting.plot_mac,
                    worst.outcome,
                    worst.reference,
                    title=f"MAC {cand.label} vs exact: {v.label}, {worst.theory}",
                ),
            )
        )
    s = data.spec
    return SectionPlan(
        text="The exact solver (dynamic stiffness with Wittrick-Williams counting) against "
        + ", ".join(f"{c.label} ({', '.join(c.theories)})" for c in s.candidates)
        + f" at their default meshes, on all {len(s.variants)} cases and postures of the "
        f"studies {', '.join(s.sources)}; modes paired by MAC.",
        tables=tuple(tables(data)),
        figures=tuple(figs),
        notes=tuple(f"{c.label}: {c.note}" for c in s.candidates if c.note),
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="validation",
    order=80,
    keys=("studies", "candidates", "modes"),
    parse=parse,
    run=lambda spec, run=None: solvers_compared(spec, run=run),
    planned=planned,
    checks=checks,
    section=section,
)
