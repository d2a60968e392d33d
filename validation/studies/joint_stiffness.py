"""Joint-stiffness sweep: the same torsional stiffness k_T at the listed joints, swept on a log
grid; exact curves, fem markers, and the stiffness at which each frequency has dropped by a
given share from its rigid-joint value (the paper's Table 7).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from matplotlib.figure import Figure

from flexmodes.model import THEORIES, Manipulator, Theory
from validation import plotting
from validation.checks import (
    FEM_REL_TOL,
    REASONS,
    RIGID_LIMIT_FACTOR,
    RIGID_LIMIT_FLOOR,
    SWEEP_MONOTONE_SLACK,
    Check,
    explain,
    worst,
)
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
from validation.tables import Cell, Table, cell

KEY = "joint_stiffness"
TITLE = "Joint-stiffness sweep"


@dataclass(frozen=True)
class SweepSpec:
    """The paper's Table 7: the same k_T at the listed joints, swept on a log grid.

    Attributes
    ----------
    base : Manipulator
    thickenings : tuple of float
    postures : tuple of tuple of float
    k_min, k_max : float
        Sweep range, N m/rad.
    points_per_decade : int
        Exact solves per decade.
    fem_points_per_decade : int
        fem solves per decade (the markers), on a subset of the same grid.
    joints : tuple of int
        1-based joints given the stiffness (1 is the shoulder).
    theory : str
    modes : int
    drop : float
        Relative drop from the rigid-joint frequency whose stiffness is reported.
    refine_iterations : int
        Illinois steps (exact solves) that sharpen each drop stiffness beyond the grid's
        interpolation.
    study : str
        The study its checks are reported under.
    """

    base: Manipulator
    thickenings: tuple[float, ...]
    postures: tuple[tuple[float, ...], ...]
    k_min: float = 1e2
    k_max: float = 1e11
    points_per_decade: int = 4
    fem_points_per_decade: int = 1
    joints: tuple[int, ...] = (1, 2)
    theory: Theory = "timoshenko"
    modes: int = 10
    drop: float = 0.01
    refine_iterations: int = 4
    study: str = KEY

    def grid(self) -> np.ndarray:
        """The exact solver's stiffnesses, N m/rad, ascending."""
        decades = math.log10(self.k_max / self.k_min)
        n = round(decades * self.points_per_decade) + 1
        return np.logspace(math.log10(self.k_min), math.log10(self.k_max), n)

    def fem_grid(self) -> np.ndarray:
        """The fem markers' stiffnesses (every ``points_per_decade / fem_points_per_decade``
        -th point of :meth:`grid`)."""
        step = max(1, round(self.points_per_decade / self.fem_points_per_decade))
        g = self.grid()
        return g[::step]

    def variants(self) -> list[Variant]:
        """Every (thickening, posture) with rigid joints, thickening-major."""
        return [make_variant(self.base, t, p) for t in self.thickenings for p in self.postures]


def with_stiffness(m: Manipulator, joints: tuple[int, ...], k: float | None) -> Manipulator:
    """``m`` with every joint in ``joints`` given stiffness ``k`` (None: rigid)."""
    for j in joints:
        m = m.with_joint_stiffness(j, k)
    return m


@dataclass(frozen=True)
class SweepData:
    """What :func:`joint_stiffness_sweep` returns.

    Attributes
    ----------
    spec : SweepSpec
    k : ndarray, shape (K,)
        N m/rad.
    exact_hz : ndarray, shape (n_thickenings, n_postures, K, modes)
    k_fem : ndarray, shape (Kf,)
    fem_hz : ndarray, shape (n_thickenings, n_postures, Kf, modes)
    exact_at_fem_hz : ndarray, shape (n_thickenings, n_postures, Kf, modes)
        The exact values at the fem markers (the same grid points).
    rigid_hz : ndarray, shape (n_thickenings, n_postures, modes)
        Exact frequencies with rigid joints.
    k_drop : ndarray, shape (n_thickenings, n_postures, modes)
        Stiffness at which each frequency is (1 - drop) times its rigid value, N m/rad;
        -inf if the frequency is still above that at ``k_min`` (the drop lies below the
        range), +inf if it is already below at ``k_max``, NaN on failure.
    slenderness : ndarray, shape (n_thickenings, 2)
        L1 / h and LT / h.
    failures : tuple of Failure
    solve_time_s : float
    grid_results : tuple of Outcome
        The exact solves on the grid, variant-major (for tracking modes by their shapes).
    """

    spec: SweepSpec
    k: np.ndarray
    exact_hz: np.ndarray
    k_fem: np.ndarray
    fem_hz: np.ndarray
    exact_at_fem_hz: np.ndarray
    rigid_hz: np.ndarray
    k_drop: np.ndarray
    slenderness: np.ndarray
    failures: tuple[Failure, ...]
    solve_time_s: float
    grid_results: tuple[Outcome, ...] = ()


class _Brackets(NamedTuple):
    """Where curves cross a level on the grid, each of shape (...,)."""

    lo: np.ndarray  #: log10 k at the grid point below the crossing
    hi: np.ndarray  #: log10 k at the grid point above it
    status: np.ndarray  #: 0 inside the grid, -1 below the range, +1 above it, 2 no data


def _drop_brackets(log_k: np.ndarray, ratio: np.ndarray, level: float) -> _Brackets:
    """Bracket the crossing ratio = level of curves that rise with k (ratio (..., K))."""
    below = ratio < level  # True at the soft end of a rising curve
    finite = np.isfinite(ratio).all(axis=-1)
    # last grid index still below the level
    idx = below.shape[-1] - 1 - np.argmax(np.flip(below, axis=-1), axis=-1)
    any_below = below.any(axis=-1)
    status = np.where(~any_below, -1, np.where(idx == below.shape[-1] - 1, 1, 0))
    status = np.where(finite, status, 2)
    j = np.clip(idx, 0, below.shape[-1] - 2)
    return _Brackets(log_k[j], log_k[j + 1], status)


def joint_stiffness_sweep(spec: SweepSpec, *, run: Runner | None = None) -> SweepData:
    """Exact frequencies on the k_T grid, fem at the markers, and the 1 % drop stiffness.

    The drop stiffness of mode i solves f_i(k) = (1 - drop) f_i(rigid): bracketed on the grid
    (the i-th frequency rises with k, Rayleigh's theorem for a stiffened system), first
    estimated by linear interpolation in log k, then refined with ``refine_iterations``
    Illinois (modified regula falsi) steps of exact solves.

    Parameters
    ----------
    spec : SweepSpec
    run : Runner, optional

    Returns
    -------
    SweepData
    """
    run = run or serial_runner()
    variants = spec.variants()
    nt, np_, m = len(spec.thickenings), len(spec.postures), spec.modes
    k, kf = spec.grid(), spec.fem_grid()

    def task(v: Variant, kk: float | None, solver: str = "analytic") -> SolveTask:
        return SolveTask(with_stiffness(v.manipulator, spec.joints, kk), solver, spec.theory, m)

    rigid_tasks = [task(v, None) for v in variants]
    grid_tasks = [task(v, float(kk)) for v in variants for kk in k]
    fem_tasks = [task(v, float(kk), "fem") for v in variants for kk in kf]
    outcomes = run(rigid_tasks + grid_tasks + fem_tasks)
    n1, n2 = len(rigid_tasks), len(rigid_tasks) + len(grid_tasks)
    rigid = np.array([frequencies(o, m) for o in outcomes[:n1]]).reshape(nt, np_, m)
    exact = np.array([frequencies(o, m) for o in outcomes[n1:n2]]).reshape(nt, np_, len(k), m)
    fem = np.array([frequencies(o, m) for o in outcomes[n2:]]).reshape(nt, np_, len(kf), m)
    at_fem = exact[:, :, np.searchsorted(k, kf), :]
    all_outcomes = list(outcomes)

    level = 1.0 - spec.drop
    log_k = np.log10(k)
    ratio = np.moveaxis(exact / rigid[:, :, None, :], 2, -1)  # (nt, np, m, K)
    lo, hi, status = _drop_brackets(log_k, ratio, level)
    # residuals g = ratio - level at the bracket ends, read off the grid
    jl = np.clip(np.searchsorted(log_k, lo), 0, len(k) - 1)
    jh = np.clip(np.searchsorted(log_k, hi), 0, len(k) - 1)
    g_lo = np.take_along_axis(ratio, jl[..., None], -1)[..., 0] - level
    g_hi = np.take_along_axis(ratio, jh[..., None], -1)[..., 0] - level
    inside = status == 0
    with np.errstate(invalid="ignore", divide="ignore"):
        x = np.where(inside, lo - g_lo * (hi - lo) / (g_hi - g_lo), np.nan)
    side = np.zeros_like(x)  # Illinois: which end was kept last time
    cells = np.argwhere(inside)
    for _ in range(spec.refine_iterations if cells.size else 0):
        tasks = [task(variants[it * np_ + ip], float(10.0 ** x[it, ip, i])) for it, ip, i in cells]
        outs = run(tasks)
        all_outcomes.extend(outs)
        c = tuple(cells.T)
        f = np.array([frequencies(o, m)[i] for o, i in zip(outs, cells[:, 2], strict=True)])
        g = f / rigid[c] - level
        low, high = np.isfinite(g) & (g < 0), np.isfinite(g) & (g >= 0)
        # Illinois: an end kept twice in a row has its residual halved
        g_hi[c] = np.where(low & (side[c] == -1), 0.5 * g_hi[c], g_hi[c])
        g_lo[c] = np.where(high & (side[c] == 1), 0.5 * g_lo[c], g_lo[c])
        lo[c], g_lo[c] = np.where(low, x[c], lo[c]), np.where(low, g, g_lo[c])
        hi[c], g_hi[c] = np.where(high, x[c], hi[c]), np.where(high, g, g_hi[c])
        side[c] = np.where(low, -1.0, np.where(high, 1.0, side[c]))
        x[c] = lo[c] - g_lo[c] * (hi[c] - lo[c]) / (g_hi[c] - g_lo[c])
    k_drop = np.where(
        status == 0, 10.0**x, np.where(status == -1, -np.inf, np.where(status == 1, np.inf, np.nan))
    )
    slender = slenderness(variants, np_)
    return SweepData(
        spec=spec,
        k=k,
        exact_hz=exact,
        k_fem=kf,
        fem_hz=fem,
        exact_at_fem_hz=at_fem,
        rigid_hz=rigid,
        k_drop=k_drop,
        slenderness=slender,
        failures=failures(all_outcomes),
        solve_time_s=elapsed(all_outcomes),
        grid_results=tuple(outcomes[n1:n2]),
    )


def checks(data: SweepData) -> list[Check]:
    """fem against exact with elastic joints, monotony in k_T, and the rigid limit."""
    variants = data.spec.variants()
    labels = [v.label for v in variants]
    fails_exact = explain(f for f in data.failures if f.task.solver == "analytic")
    return [
        _fem_check(data, labels),
        _monotone_check(data, labels, fails_exact),
        _rigid_limit_check(data, variants, fails_exact),
    ]


def _where(data: SweepData, labels: list[str], it: int, ip: int) -> str:
    """The label of thickening ``it`` in posture ``ip``."""
    return labels[it * len(data.spec.postures) + ip]


def _fem_check(data: SweepData, labels: list[str]) -> Check:
    """fem within FEM_REL_TOL of the exact frequencies at its markers."""
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(data.fem_hz - data.exact_at_fem_hz) / data.exact_at_fem_hz
    fem_values = [
        (
            rel[i],
            f"{_where(data, labels, i[0], i[1])}, k_T = {data.k_fem[i[2]]:.3g}, mode {i[3] + 1}",
        )
        for i in np.ndindex(*rel.shape)
    ]
    v, w, n = worst(fem_values, largest=True)
    return Check(
        study=data_key(data),
        name="fem matches the exact frequencies with elastic joints",
        quantity="max |f_fem - f_exact| / f_exact at the fem markers",
        sense="<=",
        tolerance=FEM_REL_TOL,
        reason=REASONS["fem"] + "; elastic joints included",
        value=v,
        worst_case=w,
        compared=n,
        failures=explain(f for f in data.failures if f.task.solver == "fem"),
    )


def _monotone_check(data: SweepData, labels: list[str], fails_exact) -> Check:
    """No exact frequency falls between neighbouring stiffnesses (beyond the slack)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        fall = -np.diff(data.exact_hz, axis=2) / data.exact_hz[:, :, 1:, :]
    mono = [
        (
            fall[i],
            f"{_where(data, labels, i[0], i[1])}, k_T = {data.k[i[2]]:.3g} -> "
            f"{data.k[i[2] + 1]:.3g}, mode {i[3] + 1}",
        )
        for i in np.ndindex(*fall.shape)
    ]
    v, w, n = worst(mono, largest=True)
    return Check(
        study=data_key(data),
        name="Exact frequencies never fall as the joints stiffen",
        quantity="max relative fall between neighbouring k_T",
        sense="<=",
        tolerance=SWEEP_MONOTONE_SLACK,
        reason=REASONS["monotone"],
        value=v,
        worst_case=w,
        compared=n,
        failures=fails_exact,
    )


def _rigid_limit_check(data: SweepData, variants, fails_exact) -> Check:
    """The stiffest joints within their bound of the rigid ones, variant by variant."""
    s = data.spec
    labels = [v.label for v in variants]
    with np.errstate(invalid="ignore", divide="ignore"):
        limit = np.abs(data.exact_hz[:, :, -1, :] - data.rigid_hz) / data.rigid_hz
    # each variant's bound: RIGID_LIMIT_FACTOR x its largest EI / (k_max L), the joint
    # compliance against a link's bending compliance, but not below round-off
    ratio = np.array(
        [max(link.EI / (link.length * s.k_max) for link in v.manipulator.links) for v in variants]
    ).reshape(len(s.thickenings), len(s.postures))
    bound = np.maximum(RIGID_LIMIT_FACTOR * ratio, RIGID_LIMIT_FLOOR)
    scaled = limit / bound[:, :, None]
    lim = [
        (scaled[i], f"{_where(data, labels, i[0], i[1])}, mode {i[2] + 1}: shift {limit[i]:.2g}")
        for i in np.ndindex(*scaled.shape)
    ]
    v, w, n = worst(lim, largest=True)
    return Check(
        study=data_key(data),
        name=f"Joints at k_T = {s.k_max:.3g} N m/rad are as good as rigid",
        quantity="max |f(k_max) - f_rigid| / f_rigid in units of its bound "
        f"max({RIGID_LIMIT_FACTOR:g} EI / (k_max L), {RIGID_LIMIT_FLOOR:g})",
        sense="<=",
        tolerance=1.0,
        reason="a joint spring takes the share (EI / (k L)) M_joint^2 / <M^2> <= ~4 EI / (k L) "
        "of a mode's strain energy and lowers its frequency by about half that share; the "
        f"bound is {RIGID_LIMIT_FACTOR:g} EI / (k_max L) per case (from "
        f"{ratio.min():.1g} to {ratio.max():.1g} here), floored at the exact solver's "
        "round-off",
        value=v,
        worst_case=w,
        compared=n,
        failures=fails_exact,
    )


def tables(data: SweepData) -> list[Table]:
    """The drop stiffnesses (shown), the exact and fem frequencies on the grid (data)."""
    s = data.spec
    rows: list[tuple[Cell, ...]] = []
    grid_rows: list[tuple[Cell, ...]] = []
    fem_rows: list[tuple[Cell, ...]] = []
    rigid_rows: list[tuple[Cell, ...]] = []
    for it, t in enumerate(s.thickenings):
        for ip, p in enumerate(s.postures):
            ang = ",".join(f"{a:g}" for a in p)
            rows.append(
                (t, cell(data.slenderness[it, 0]), ang, *(cell(x) for x in data.k_drop[it, ip]))
            )
            rigid_rows.append((t, ang, *(cell(x) for x in data.rigid_hz[it, ip])))
            for ik, k in enumerate(data.k):
                grid_rows.append((t, ang, cell(k), *(cell(x) for x in data.exact_hz[it, ip, ik])))
            for ik, k in enumerate(data.k_fem):
                fem_rows.append((t, ang, cell(k), *(cell(x) for x in data.fem_hz[it, ip, ik])))
    modes = tuple(f"mode {k + 1}" for k in range(s.modes))
    joints = " and ".join("shoulder" if j == 1 else f"joint {j}" for j in s.joints)
    return [
        Table(
            key="joint_stiffness_drop",
            title=f"Stiffness (N m/rad) below which each frequency has dropped "
            f"{100 * s.drop:g} % from its rigid-joint value",
            columns=("thickening", "L1/h", "posture", *modes),
            rows=tuple(rows),
            formats=("g", ".4g", "", *(".3g" for _ in modes)),
            caption=f"k_T of the {joints} together; {s.theory} theory; exact solver, "
            f"bracketed on the grid ({s.points_per_decade} points a decade from "
            f"{s.k_min:g} to {s.k_max:g}) and refined by {s.refine_iterations} regula-falsi "
            "steps. 'below range': still within the drop at the softest joint swept.",
        ),
        Table(
            key="joint_stiffness_rigid",
            title="Rigid-joint frequencies (Hz)",
            columns=("thickening", "posture", *modes),
            rows=tuple(rigid_rows),
            formats=("g", "", *(".6g" for _ in modes)),
            show=False,
        ),
        Table(
            key="joint_stiffness_exact",
            title="Exact frequencies (Hz) against k_T",
            columns=("thickening", "posture", "k_T N m/rad", *modes),
            rows=tuple(grid_rows),
            formats=("g", "", ".3g", *(".8g" for _ in modes)),
            show=False,
        ),
        Table(
            key="joint_stiffness_fem",
            title="fem frequencies (Hz) against k_T",
            columns=("thickening", "posture", "k_T N m/rad", *modes),
            rows=tuple(fem_rows),
            formats=("g", "", ".3g", *(".8g" for _ in modes)),
            show=False,
        ),
    ]


def plot(data: SweepData) -> Figure:
    """The paper's Table 7 as a grid: rows modes, columns postures, one log-x panel each.

    Each panel shows f / f_rigid against k_T: exact curves (lines) and fem markers, one
    colour and marker per thickening factor; the dashed line is the drop level.
    """
    s = data.spec
    m, np_ = s.modes, len(s.postures)
    fig = plotting.new_figure(3.4 * np_ + 1.0, 1.9 * m + 0.6)
    axes = fig.subplots(m, np_, squeeze=False, sharex=True)
    level = 1.0 - s.drop
    for k in range(m):
        for ip, p in enumerate(s.postures):
            ax = axes[k, ip]
            for it, t in enumerate(s.thickenings):
                ref = data.rigid_hz[it, ip, k]
                colour = plotting.COLOURS[it % 10]
                ax.plot(data.k, data.exact_hz[it, ip, :, k] / ref, color=colour, lw=1.2)
                ax.plot(
                    data.k_fem,
                    data.fem_hz[it, ip, :, k] / ref,
                    ls="none",
                    marker=plotting.MARKERS[it % 10],
                    ms=4,
                    mfc="none",
                    color=colour,
                    label=f"x{t:g} (L1/h {data.slenderness[it, 0]:.3g})",
                )
            ax.axhline(level, color="0.4", ls="--", lw=0.7)
            ax.set_xscale("log")
            ax.grid(True, which="both", alpha=0.25)
            ax.tick_params(labelsize=7)
            if k == 0:
                ax.set_title(f"θ = ({plotting.posture_text(p)})", fontsize=9)
            if ip == 0:
                ax.set_ylabel(f"mode {k + 1}\nf / f_rigid", fontsize=8)
            if k == m - 1:
                ax.set_xlabel("k_T (N m/rad)", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside upper center", ncol=len(s.thickenings), fontsize=8)
    return fig


def data_key(data: SweepData) -> str:
    """The study a sweep's checks are reported under."""
    return data.spec.study


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> SweepSpec:
    """The ``[joint_stiffness]`` table of a study file."""
    base = r.case(t, KEY)
    k_min = r.number(t, "k_min", KEY, 1e2, above=0.0)
    k_max = r.number(t, "k_max", KEY, 1e11, above=k_min)
    joints = r.integers(t, "joints", KEY, [j + 1 for j in range(base.n_links)], 1)
    for i, j in enumerate(joints):
        if j > base.n_links:
            raise r.fail(f"{KEY}.joints[{i}]", repr(j), f"a joint number in 1..{base.n_links}")
    drop = r.number(t, "drop", KEY, 0.01, above=0.0, below=1.0)
    return SweepSpec(
        base=base,
        thickenings=r.numbers(t, "thickenings", KEY, [1.0], above=0.0),
        postures=r.postures(t, KEY, base, default=[base.angles_deg[1:]]),
        k_min=k_min,
        k_max=k_max,
        points_per_decade=r.integer(t, "points_per_decade", KEY, 4, 1),
        fem_points_per_decade=r.integer(t, "fem_points_per_decade", KEY, 1, 1),
        joints=tuple(joints),
        theory=r.choice(t, "theory", KEY, THEORIES, "timoshenko"),
        modes=r.integer(t, "modes", KEY, ctx.modes, 1),
        drop=drop,
        refine_iterations=r.integer(t, "refine_iterations", KEY, 4, 0),
    )


def planned(spec: SweepSpec) -> int:
    """Solves asked for at most (every drop refined in every iteration)."""
    nv = len(spec.thickenings) * len(spec.postures)
    per = 1 + len(spec.grid()) + len(spec.fem_grid()) + spec.refine_iterations * spec.modes
    return nv * per


def section(data: SweepData, checks_: Sequence[Check]) -> SectionPlan:
    """Text, tables and figure of the study."""
    s = data.spec
    step = max(1, round(s.points_per_decade / s.fem_points_per_decade))
    return SectionPlan(
        text=f"{s.base.name}: the same torsional stiffness k_T at joints "
        f"{', '.join(map(str, s.joints))} from {s.k_min:g} to {s.k_max:g} N m/rad "
        f"({s.points_per_decade} exact solves a decade, fem every {step}), thickenings "
        f"{', '.join(f'{t:g}' for t in s.thickenings)}, postures {postures_text(s.postures)} "
        f"degrees, {s.theory} theory.",
        tables=tuple(tables(data)),
        figures=(
            FigurePlan(
                "joint_stiffness_grid",
                "Frequencies against joint stiffness",
                "f / f_rigid against k_T; lines: exact, markers: fem; one colour and marker per "
                f"thickening; dashed: the {100 * s.drop:g} % drop.",
                lambda: plot(data),
            ),
        ),
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=50,
    keys=(
        "case",
        "thickenings",
        "postures",
        "k_min",
        "k_max",
        "points_per_decade",
        "fem_points_per_decade",
        "joints",
        "theory",
        "modes",
        "drop",
        "refine_iterations",
    ),
    parse=parse,
    run=lambda spec, run=None: joint_stiffness_sweep(spec, run=run),
    planned=planned,
    checks=checks,
    section=section,
)
