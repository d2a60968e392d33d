"""Natural frequencies of one arm in its postures: the exact solver with fem and exudyn beside
it (relative differences, MAC, each solver's own error estimate), each mode's kind, and the
exact frequencies of the other theories paired by MAC (do shear and axial dynamics matter?).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from flexmodes.model import THEORIES, Manipulator, Theory
from flexmodes.results import SOLVERS, ModalResult
from validation import plotting
from validation.checks import (
    ORDERED_THEORIES,
    Check,
    candidate_tolerances,
    order_check,
    pairing_checks,
)
from validation.compare import ModePairing, pair_modes
from validation.runner import Failure, Outcome, Runner, SolveTask, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import (
    StudyReader,
    Variant,
    accuracy_text,
    elapsed,
    failures,
    frequencies,
    make_variant,
    posture_key,
)
from validation.tables import Cell, Table, cell, paired_on_reference

KEY = "arm"
TITLE = "Natural frequencies"
#: Solvers that have no model of an axially rigid link.
NO_INEXTENSIBLE = ("exudyn",)


@dataclass(frozen=True)
class ArmSpec:
    """One arm in several postures.

    Attributes
    ----------
    base : Manipulator
    postures : tuple of tuple of float
        theta_2 ... theta_n of each, degrees.
    theory : str
        The theory the solvers are compared in.
    theories : tuple of str
        The theories compared by the exact solver, ``theory`` first.
    solvers : tuple of str
        ``analytic`` first (the reference), then the solvers compared with it.
    modes : int
    notes : tuple of str
        What was left out, and why.
    """

    base: Manipulator
    postures: tuple[tuple[float, ...], ...]
    theory: Theory = "timoshenko"
    theories: tuple[Theory, ...] = THEORIES
    solvers: tuple[str, ...] = SOLVERS
    modes: int = 10
    notes: tuple[str, ...] = ()

    def variants(self) -> list[Variant]:
        """One per posture."""
        return [make_variant(self.base, 1.0, p) for p in self.postures]


@dataclass(frozen=True)
class ArmData:
    """What :func:`natural_frequencies` returns.

    Attributes
    ----------
    spec : ArmSpec
    results : dict
        (i_posture, theory, solver) -> outcome (solvers other than analytic only in
        ``spec.theory``).
    solver_pairings : dict
        (i_posture, solver) -> the solver's modes paired with the exact ones (or None).
    theory_pairings : dict
        (i_posture, theory) -> the exact modes of ``theory`` paired with those of
        ``spec.theory`` (or None).
    failures : tuple of Failure
    solve_time_s : float
    """

    spec: ArmSpec
    results: dict[tuple[int, Theory, str], Outcome]
    solver_pairings: dict[tuple[int, str], ModePairing | None]
    theory_pairings: dict[tuple[int, str], ModePairing | None]
    failures: tuple[Failure, ...]
    solve_time_s: float

    def exact(self, ip: int, theory: Theory | None = None) -> Outcome:
        """The exact outcome at posture ``ip`` (in ``spec.theory`` by default)."""
        return self.results[ip, theory or self.spec.theory, "analytic"]


def _pair(a: Outcome, b: Outcome) -> ModePairing | None:
    if isinstance(a, ModalResult) and isinstance(b, ModalResult):
        return pair_modes(a, b)
    return None


def _keys(spec: ArmSpec) -> list[tuple[int, Theory, str]]:
    keys: list[tuple[int, Theory, str]] = []
    for ip in range(len(spec.postures)):
        keys += [(ip, th, "analytic") for th in spec.theories]
        keys += [(ip, spec.theory, s) for s in spec.solvers[1:]]
    return keys


def natural_frequencies(spec: ArmSpec, *, run: Runner | None = None) -> ArmData:
    """Solve the arm in every posture: exactly in every theory, by each solver in one.

    Parameters
    ----------
    spec : ArmSpec
    run : Runner, optional

    Returns
    -------
    ArmData
    """
    run = run or serial_runner()
    variants = spec.variants()
    keys = _keys(spec)
    tasks = [SolveTask(variants[ip].manipulator, s, th, spec.modes) for ip, th, s in keys]
    outcomes = run(tasks)
    results = dict(zip(keys, outcomes, strict=True))
    n = len(variants)
    return ArmData(
        spec=spec,
        results=results,
        solver_pairings={
            (ip, s): _pair(results[ip, spec.theory, s], results[ip, spec.theory, "analytic"])
            for ip in range(n)
            for s in spec.solvers[1:]
        },
        theory_pairings={
            (ip, th): _pair(results[ip, th, "analytic"], results[ip, spec.theory, "analytic"])
            for ip in range(n)
            for th in spec.theories[1:]
        },
        failures=failures(outcomes),
        solve_time_s=elapsed(outcomes),
    )


# --------------------------------------------------------------------------------------------


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> ArmSpec:
    """The ``[arm]`` table of a study file."""
    base = r.case(t, KEY)
    theory = r.choice(t, "theory", KEY, THEORIES, "timoshenko")
    others = r.choices(t, "theories", KEY, THEORIES, THEORIES)
    theories = (theory, *(th for th in others if th != theory))
    solvers = r.choices(t, "solvers", KEY, SOLVERS, SOLVERS)
    if solvers[0] != "analytic":
        raise r.fail(f"{KEY}.solvers", repr(list(solvers)), "a list starting with 'analytic'")
    notes = []
    if theory == "inextensible":
        dropped = [s for s in solvers if s in NO_INEXTENSIBLE]
        solvers = tuple(s for s in solvers if s not in NO_INEXTENSIBLE)
        if dropped:
            notes.append(
                f"{', '.join(dropped)} left out: it has no axially rigid beam element, so it "
                "cannot model the inextensible theory."
            )
    return ArmSpec(
        base=base,
        postures=r.postures(t, KEY, base, default=[base.angles_deg[1:]]),
        theory=theory,
        theories=theories,
        solvers=solvers,
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
        notes=tuple(notes),
    )


def planned(spec: ArmSpec) -> int:
    """Solves asked for."""
    return len(spec.postures) * (len(spec.theories) + len(spec.solvers) - 1)


def checks(data: ArmData) -> list[Check]:
    """Each solver against the exact one (frequencies and MAC), and the theories' order."""
    s = data.spec
    variants = s.variants()
    out = []
    for solver in s.solvers[1:]:
        pairs = [
            (f"{variants[ip].label}, {s.theory}", pairing)
            for ip in range(len(variants))
            if (pairing := data.solver_pairings[ip, solver]) is not None
        ]
        fails = [
            o
            for (ip, th, sv), o in data.results.items()
            if sv in (solver, "analytic") and th == s.theory and isinstance(o, Failure)
        ]
        out.extend(
            pairing_checks(
                study=KEY,
                label=solver,
                solver=solver,
                method=None,
                pairings=pairs,
                failures=fails,
                scope=s.theory,
            )
        )
    for low, high in ORDERED_THEORIES:
        if low not in s.theories or high not in s.theories:
            continue
        values = []
        for ip, v in enumerate(variants):
            fl = frequencies(data.exact(ip, low), s.modes)
            fh = frequencies(data.exact(ip, high), s.modes)
            with np.errstate(invalid="ignore", divide="ignore"):
                excess = (fl - fh) / fh
            values += [(float(excess[k]), f"{v.label}, mode {k + 1}") for k in range(s.modes)]
        exact_fails = [
            o
            for (_, th, sv), o in data.results.items()
            if sv == "analytic" and th in (low, high) and isinstance(o, Failure)
        ]
        out.append(order_check(study=KEY, low=low, high=high, excess=values, failures=exact_fails))
    return out


def _kind(result: Outcome, k: int) -> tuple[str, float]:
    if not isinstance(result, ModalResult) or k >= result.n_modes:
        return "–", math.nan
    if result.frequencies_hz[k] == 0.0:
        return "rigid", math.nan
    fr = result.axial_energy_fraction
    share = math.nan if fr is None else float(fr[k])
    if math.isnan(share):
        return "–", share
    return ("axial" if share > 0.5 else "bending"), 100.0 * share


def _estimate(result: Outcome, modes: int) -> np.ndarray:
    out = np.full(modes, np.nan)
    if isinstance(result, ModalResult) and result.accuracy is not None:
        fe = np.asarray(result.accuracy.frequency_error, float)[:modes]
        out[: len(fe)] = fe
    return out


def frequency_table(data: ArmData, ip: int) -> Table:
    """Exact frequencies with each solver's difference, MAC and own error estimate."""
    s = data.spec
    v = s.variants()[ip]
    exact = data.exact(ip)
    f = frequencies(exact, s.modes)
    est = _estimate(exact, s.modes)
    columns = ["mode", "f exact Hz", "exact est. error", "kind", "axial share %"]
    formats = ["d", ".10g", "rel", "", ".3g"]
    cols: list[np.ndarray] = []
    for solver in s.solvers[1:]:
        rel, mac, _ = paired_on_reference(data.solver_pairings[ip, solver], s.modes)
        columns += [f"{solver} rel. diff", f"{solver} MAC", f"{solver} est. error"]
        formats += ["rel", ".6f", "rel"]
        # the solver's own estimate of the mode paired with each exact one
        own = _estimate(data.results[ip, s.theory, solver], s.modes)
        pairing = data.solver_pairings[ip, solver]
        by_exact = np.full(s.modes, np.nan)
        if pairing is not None:
            keep = (pairing.index_b < s.modes) & (pairing.index_a < s.modes)
            by_exact[pairing.index_b[keep]] = own[pairing.index_a[keep]]
        cols += [rel, mac, by_exact]
    rows: list[tuple[Cell, ...]] = []
    for k in range(s.modes):
        kind, share = _kind(exact, k)
        rows.append((k + 1, cell(f[k]), cell(est[k]), kind, share, *(cell(c[k]) for c in cols)))
    return Table(
        key=f"arm_frequencies_{posture_key(v.angles_deg)}",
        title=f"Natural frequencies at {v.posture_text} deg ({s.theory})",
        columns=tuple(columns),
        rows=tuple(rows),
        formats=tuple(formats),
        caption="Exact frequencies (dynamic stiffness with Wittrick-Williams counting); kind "
        "and axial share from each mode's strain energy; each solver's mode paired with the "
        "exact one by MAC, its relative difference (f - f_exact) / f_exact, and the error "
        "each solver estimates for itself ('–' where it gives none). Below 1e-12 is "
        "round-off.",
    )


def theory_table(data: ArmData, ip: int) -> Table:
    """The exact frequencies of each other theory, paired by MAC with the main theory's."""
    s = data.spec
    v = s.variants()[ip]
    f = frequencies(data.exact(ip), s.modes)
    columns = ["mode", f"f {s.theory} Hz"]
    formats = ["d", ".8g"]
    cols: list[np.ndarray] = []
    for th in s.theories[1:]:
        rel, mac, partner = paired_on_reference(data.theory_pairings[ip, th], s.modes)
        other = frequencies(data.exact(ip, th), s.modes)
        fp = np.array([other[int(j) - 1] if np.isfinite(j) else np.nan for j in partner])
        columns += [f"f {th} Hz", f"Δ% {th}", f"{th} mode", f"MAC {th}"]
        formats += [".8g", ".3g", "g", ".4f"]
        cols += [fp, 100.0 * rel, partner, mac]
    rows = [(k + 1, cell(f[k]), *(cell(c[k]) for c in cols)) for k in range(s.modes)]
    return Table(
        key=f"arm_theories_{posture_key(v.angles_deg)}",
        title=f"Theories compared at {v.posture_text} deg",
        columns=tuple(columns),
        rows=tuple(rows),
        formats=tuple(formats),
        caption=f"Exact frequencies; each mode of {s.theory} beside its MAC partner in the "
        "other theories (their mode number, frequency and Δ% = 100 (f - f_ref) / f_ref). A "
        "few per cent or more means shear deformation (Euler-Bernoulli) or axial dynamics "
        "(inextensible) matter for this arm; a MAC near 0 means the partner lies beyond the "
        "modes computed.",
    )


def plot(data: ArmData, tolerances: Mapping[str, float]) -> Figure:
    """|f - f_exact| / f_exact per exact mode, each solver and posture, with tolerances."""
    s = data.spec
    fig = plotting.new_figure(7.5, 3.6)
    ax = fig.subplots()
    x = np.arange(1, s.modes + 1)
    for i_s, solver in enumerate(s.solvers[1:]):
        for ip, v in enumerate(s.variants()):
            rel, _, _ = paired_on_reference(data.solver_pairings[ip, solver], s.modes)
            y = np.abs(rel)
            y = np.where(y > 0, np.maximum(y, 1e-16), np.nan)
            ax.plot(
                x + 0.08 * ip,
                y,
                ls="none",
                marker=plotting.MARKERS[ip % 10],
                color=plotting.COLOURS[i_s % 10],
                label=f"{solver} at {v.posture_text}",
            )
        if solver in tolerances:
            ax.axhline(
                tolerances[solver],
                color=plotting.COLOURS[i_s % 10],
                ls="--",
                lw=0.9,
                label=f"{solver} tolerance",
            )
    plotting.log_scales(ax)
    ax.set_xlabel("exact mode")
    ax.set_ylabel("|f - f_exact| / f_exact")
    ax.set_xticks(x)
    ax.grid(True, which="both", axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.set_title(
        f"{s.base.name}: each solver against the exact frequencies ({s.theory})", fontsize=9
    )
    return fig


def section(data: ArmData, checks_: Sequence[Check]) -> SectionPlan:
    """Per posture: the frequency table and the theory table; one figure of the solvers."""
    s = data.spec
    tables = []
    for ip in range(len(s.postures)):
        tables.append(frequency_table(data, ip))
        if len(s.theories) > 1:
            tables.append(theory_table(data, ip))
    notes = list(s.notes)
    for key, outcome in data.results.items():
        for w in accuracy_text(outcome):
            notes.append(f"{key[2]} ({key[1]}) at {s.variants()[key[0]].posture_text}: {w}")
    tolerances = {sv: candidate_tolerances(sv, None).frequency for sv in s.solvers[1:]}
    figures: tuple[FigurePlan, ...] = ()
    if len(s.solvers) > 1:
        figures = (
            FigurePlan(
                "arm_solver_differences",
                "Each solver against the exact frequencies",
                "Relative difference of each MAC-paired mode from the exact frequency, per "
                "posture; dashed: each solver's tolerance. Points missing on a log axis are "
                "exact agreements.",
                lambda: plot(data, tolerances),
            ),
        )
    others = [sv for sv in s.solvers[1:]]
    text = (
        f"{s.base.name} in the posture{'s' if len(s.postures) > 1 else ''} "
        f"{', '.join(v.posture_text for v in s.variants())} deg: the first {s.modes} natural "
        f"frequencies from the exact solver in the {s.theory} theory"
    )
    if others:
        text += f", with {' and '.join(others)} at their default meshes beside them"
    if len(s.theories) > 1:
        text += f"; then the exact frequencies in {', '.join(s.theories[1:])}, mode by mode"
    return SectionPlan(text=text + ".", tables=tuple(tables), figures=figures, notes=tuple(notes))


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=30,
    keys=("case", "postures", "theory", "theories", "solvers", "modes"),
    parse=parse,
    run=lambda spec, run=None: natural_frequencies(spec, run=run),
    planned=planned,
    checks=checks,
    section=section,
)
