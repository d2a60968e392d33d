"""Joint flexibility of one arm: each joint's torsional stiffness swept on its own over a
range chosen from the arm (around E I / L of the links it joins), exact curves with fem
markers, modes tracked by their shapes (MAC) across the sweep, and the stiffness above which
the joint is as good as rigid to a given share (1 %) in every mode computed.

Each joint's sweep is the joint-stiffness study (:mod:`validation.studies.joint_stiffness`)
on that joint alone; the others keep the values of the case file.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from flexmodes.model import THEORIES, Manipulator, Theory
from flexmodes.results import ModalResult
from validation import plotting
from validation.checks import Check
from validation.compare import pair_modes
from validation.runner import Failure, Runner, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies import joint_stiffness as js
from validation.studies.base import StudyReader, failures
from validation.studies.model import joint_scale
from validation.tables import Table, cell

KEY = "joint_flexibility"
TITLE = "Joint flexibility"
#: Consecutive grid points whose modes have a MAC above this continue one curve.
TRACK_MAC = 0.5


@dataclass(frozen=True)
class FlexibilitySpec:
    """Every listed joint swept on its own.

    Attributes
    ----------
    base : Manipulator
    posture : tuple of float
    joints : tuple of int
        1-based (1 is the shoulder).
    k_relative : tuple of float
        (low, high): each joint's range runs from low x the smallest to high x the largest
        E I / L of the links it joins.
    theory : str
    modes : int
    points_per_decade, fem_points_per_decade, refine_iterations : int
    drop : float
        "As good as rigid to ``drop``": every frequency within that share of its rigid value.
    """

    base: Manipulator
    posture: tuple[float, ...]
    joints: tuple[int, ...]
    k_relative: tuple[float, float] = (1e-3, 1e3)
    theory: Theory = "timoshenko"
    modes: int = 10
    points_per_decade: int = 4
    fem_points_per_decade: int = 1
    refine_iterations: int = 4
    drop: float = 0.01

    def sweep(self, joint: int) -> js.SweepSpec:
        """The joint-stiffness specification of one joint."""
        lo, hi = joint_scale(self.base, joint)
        # whole decades, so that the fem markers fall on the exact grid
        k_min = 10.0 ** math.floor(math.log10(self.k_relative[0] * lo))
        k_max = 10.0 ** math.ceil(math.log10(self.k_relative[1] * hi))
        return js.SweepSpec(
            base=self.base,
            thickenings=(1.0,),
            postures=(self.posture,),
            k_min=k_min,
            k_max=k_max,
            points_per_decade=self.points_per_decade,
            fem_points_per_decade=self.fem_points_per_decade,
            joints=(joint,),
            theory=self.theory,
            modes=self.modes,
            drop=self.drop,
            refine_iterations=self.refine_iterations,
            study=KEY,
        )


@dataclass(frozen=True)
class FlexibilityData:
    """What :func:`joint_flexibility` returns.

    Attributes
    ----------
    spec : FlexibilitySpec
    sweeps : tuple of SweepData
        One per joint.
    tracks : tuple of ndarray
        Per joint, shape (K, modes): the curve each sorted mode of each grid point belongs
        to (curves continue where consecutive modes have MAC > 0.5).
    failures : tuple of Failure
    solve_time_s : float
    """

    spec: FlexibilitySpec
    sweeps: tuple[js.SweepData, ...]
    tracks: tuple[np.ndarray, ...]
    failures: tuple[Failure, ...]
    solve_time_s: float

    def rigid_above(self, i: int) -> tuple[float, int | None]:
        """(stiffness above which joint ``i`` (0-based in spec.joints) is as good as rigid,
        the 1-based mode that sets it); +inf if some mode is not within the drop at the top
        of the range, NaN without data."""
        kd = self.sweeps[i].k_drop[0, 0]
        if not np.isfinite(kd).any() and not np.isinf(kd).any():
            return math.nan, None
        worst = np.where(np.isnan(kd), -np.inf, kd)
        k = int(np.argmax(worst))
        return float(worst[k]), k + 1


def track_modes(results: Sequence[Any], modes: int) -> np.ndarray:
    """Curve labels of the sorted modes along a sweep, from MAC of neighbouring points.

    Parameters
    ----------
    results : sequence of outcomes
        The exact results at the grid points, in order.
    modes : int

    Returns
    -------
    ndarray of int, shape (K, modes)
        Equal labels: one curve. A mode whose MAC with every mode of the previous point is
        at most :data:`TRACK_MAC` (it came into the window from above, or a solve failed)
        starts a new curve.
    """
    k_count = len(results)
    labels = np.full((k_count, modes), -1, dtype=int)
    following = 0
    for k, r in enumerate(results):
        prev = results[k - 1] if k else None
        if isinstance(r, ModalResult) and isinstance(prev, ModalResult):
            p = pair_modes(r, prev)
            ok = (p.mac_paired > TRACK_MAC) & (p.index_a < modes) & (p.index_b < modes)
            labels[k, p.index_a[ok]] = labels[k - 1, p.index_b[ok]]
        new = labels[k] < 0
        labels[k, new] = following + np.arange(int(new.sum()))
        following += int(new.sum())
    return labels


def joint_flexibility(spec: FlexibilitySpec, *, run: Runner | None = None) -> FlexibilityData:
    """Sweep every listed joint, track the modes, find each joint's rigid limit."""
    run = run or serial_runner()
    sweeps = tuple(js.joint_stiffness_sweep(spec.sweep(j), run=run) for j in spec.joints)
    tracks = tuple(track_modes(s.grid_results, spec.modes) for s in sweeps)
    return FlexibilityData(
        spec=spec,
        sweeps=sweeps,
        tracks=tracks,
        failures=failures([f for s in sweeps for f in s.failures]),
        solve_time_s=float(sum(s.solve_time_s for s in sweeps)),
    )


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> FlexibilitySpec:
    """The ``[joint_flexibility]`` table of a study file."""
    base = r.case(t, KEY)
    joints = r.integers(t, "joints", KEY, [j + 1 for j in range(base.n_links)], 1)
    for i, j in enumerate(joints):
        if j > base.n_links:
            raise r.fail(f"{KEY}.joints[{i}]", repr(j), f"a joint number in 1..{base.n_links}")
    rel = r.numbers(t, "k_relative", KEY, [1e-3, 1e3], above=0.0)
    if len(rel) != 2 or not rel[0] < rel[1]:
        raise r.fail(f"{KEY}.k_relative", repr(list(rel)), "two numbers [low, high], low < high")
    return FlexibilitySpec(
        base=base,
        posture=r.posture(t.get("posture", list(base.angles_deg[1:])), f"{KEY}.posture", base),
        joints=joints,
        k_relative=(rel[0], rel[1]),
        theory=r.choice(t, "theory", KEY, THEORIES, "timoshenko"),
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
        points_per_decade=r.integer(t, "points_per_decade", KEY, 4, 1),
        fem_points_per_decade=r.integer(t, "fem_points_per_decade", KEY, 1, 1),
        refine_iterations=r.integer(t, "refine_iterations", KEY, 4, 0),
        drop=r.number(t, "drop", KEY, 0.01, above=0.0, below=1.0),
    )


def checks(data: FlexibilityData) -> list[Check]:
    """The joint-stiffness checks of every joint's sweep, named by joint."""
    out = []
    for j, sweep in zip(data.spec.joints, data.sweeps, strict=True):
        for c in js.checks(sweep):
            out.append(dataclasses.replace(c, name=f"joint {j}: {c.name[0].lower()}{c.name[1:]}"))
    return out


def tables(data: FlexibilityData) -> list[Table]:
    """Each joint's rigid limit (shown), and every mode's drop stiffness (shown)."""
    s = data.spec
    rows, mode_rows = [], []
    for i, (j, sweep) in enumerate(zip(s.joints, data.sweeps, strict=True)):
        lo, _ = joint_scale(s.base, j)
        k_rigid, mode = data.rigid_above(i)
        rows.append(
            (
                j,
                lo,
                sweep.spec.k_min,
                sweep.spec.k_max,
                k_rigid,
                k_rigid / lo if math.isfinite(k_rigid) else math.nan,
                mode,
            )
        )
        mode_rows.append((j, *(cell(x) for x in sweep.k_drop[0, 0])))
    modes = tuple(f"mode {k + 1}" for k in range(s.modes))
    share = f"{100 * s.drop:g} %"
    return [
        Table(
            key="joint_flexibility_rigid",
            title=f"Stiffness above which each joint is as good as rigid to {share}",
            columns=(
                "joint",
                "min E I / L N m/rad",
                "k_T from",
                "k_T to",
                f"rigid to {share} above N m/rad",
                "that / min E I / L",
                "set by mode",
            ),
            rows=tuple(rows),
            formats=("d", ".4g", ".3g", ".3g", ".3g", ".3g", "g"),
            caption=f"Above this k_T every one of the first {s.modes} frequencies is within "
            f"{share} of its rigid-joint value (the frequencies rise with k_T, so it holds for "
            "every stiffer joint too); 'above range': some mode is not yet within it at the "
            "stiffest joint swept.",
        ),
        Table(
            key="joint_flexibility_drop",
            title=f"Stiffness (N m/rad) below which each frequency has dropped {share}",
            columns=("joint", *modes),
            rows=tuple(mode_rows),
            formats=("d", *(".3g" for _ in modes)),
            caption="Mode by mode in frequency order; exact solver, bracketed on the grid and "
            f"refined by {s.refine_iterations} regula-falsi steps. 'below range': the mode "
            "is within the drop even at the softest joint swept.",
        ),
    ]


def plot(data: FlexibilityData, i: int) -> Figure:
    """Frequencies against one joint's k_T: tracked exact curves, fem markers, rigid limit."""
    s = data.spec
    sweep = data.sweeps[i]
    labels = data.tracks[i]
    f = sweep.exact_hz[0, 0]  # (K, modes)
    fig = plotting.new_figure(7.0, 4.2)
    ax = fig.subplots()
    for n, label in enumerate(np.unique(labels)):
        ks, ms = np.nonzero(labels == label)
        y = f[ks, ms]
        ax.plot(sweep.k[ks], np.where(y > 0, y, np.nan), color=plotting.COLOURS[n % 10], lw=1.3)
    fem = sweep.fem_hz[0, 0]
    ax.plot(
        np.repeat(sweep.k_fem, s.modes),
        np.where(fem > 0, fem, np.nan).reshape(-1),
        ls="none",
        marker="o",
        ms=4,
        mfc="none",
        color="k",
        label="fem",
    )
    rigid = sweep.rigid_hz[0, 0]
    ax.plot(
        np.full(s.modes, sweep.k[-1] * 1.6),
        np.where(rigid > 0, rigid, np.nan),
        ls="none",
        marker="_",
        ms=12,
        color="0.3",
        label="rigid joint",
        clip_on=False,
    )
    k_rigid, _ = data.rigid_above(i)
    if math.isfinite(k_rigid):
        ax.axvline(
            k_rigid,
            color="#c2410c",
            ls="--",
            lw=1.0,
            label=f"rigid to {100 * s.drop:g} % above {k_rigid:.3g}",
        )
    lo, _ = joint_scale(s.base, s.joints[i])
    ax.axvline(lo, color="0.5", ls=":", lw=0.9, label=f"E I / L = {lo:.3g}")
    ax.set_xscale("log")
    plotting.log_scales(ax, x=False)
    ax.grid(True, which="both", alpha=0.25)
    ax.set_xlabel(f"k_T of joint {s.joints[i]} (N m/rad)")
    ax.set_ylabel("frequency (Hz)")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(
        f"{s.base.name}: joint {s.joints[i]} ({s.theory}); lines: exact, one per "
        "mode followed by MAC",
        fontsize=9,
    )
    return fig


def section(data: FlexibilityData, checks_: Sequence[Check]) -> SectionPlan:
    """The tables and one figure per joint."""
    s = data.spec
    lo, hi = s.k_relative
    figures = tuple(
        FigurePlan(
            f"joint_flexibility_{j}",
            f"Frequencies against the stiffness of joint {j}",
            "Exact frequencies (lines) with each curve following one mode by its shape (MAC "
            "between neighbouring stiffnesses), not the frequency order, so curves cross "
            "where modes cross; circles: fem at its default mesh; ticks at the right: the "
            "rigid joint; dashed: the stiffness above which the joint is as good as rigid; "
            "dotted: E I / L of the softer link it joins.",
            functools.partial(plot, data, i),
        )
        for i, j in enumerate(s.joints)
    )
    return SectionPlan(
        text=f"{s.base.name} at ({', '.join(f'{a:g}' for a in s.posture)}) deg, {s.theory}: "
        f"each joint's torsional stiffness k_T swept on its own from about {lo:g} x to "
        f"{hi:g} x E I / L of the links it joins (whole decades, {s.points_per_decade} exact "
        "solves a decade), the other joints as in the case file; the first "
        f"{s.modes} frequencies.",
        tables=tuple(tables(data)),
        figures=figures,
    )


def planned(spec: FlexibilitySpec) -> int:
    """Solves asked for at most."""
    return sum(js.planned(spec.sweep(j)) for j in spec.joints)


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=55,
    keys=(
        "case",
        "posture",
        "joints",
        "k_relative",
        "theory",
        "modes",
        "points_per_decade",
        "fem_points_per_decade",
        "refine_iterations",
        "drop",
    ),
    parse=parse,
    run=lambda spec, run=None: joint_flexibility(spec, run=run),
    planned=planned,
    checks=checks,
    section=section,
)
