"""The posture map of a two- or three-link arm: its first exact frequencies over the joint
angles (line plots for two links, heat maps for three), from :func:`analytic.sweep`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from flexmodes.model import THEORIES, Manipulator, Theory
from validation import plotting
from validation.checks import Check, explain, worst
from validation.runner import Failure, PostureSweepResult, PostureSweepTask, Runner, serial_runner
from validation.studies import FigurePlan, ParseContext, SectionPlan, Study
from validation.studies.base import StudyReader, failures
from validation.tables import Table, cell

KEY = "posture_map"
TITLE = "Posture map"
#: Postures per task (one task is one call of analytic.sweep on a worker).
BLOCK = 96
#: A posture and its mirror image (every angle negated) have the same frequencies exactly;
#: their difference can only be the exact solver's root accuracy (1e-12), with a margin.
MIRROR_TOL = 1e-9


@dataclass(frozen=True)
class PostureMapSpec:
    """The grid of postures.

    Attributes
    ----------
    base : Manipulator
        Two or three links.
    axes : tuple of ndarray
        The angles of theta_2 (and theta_3), degrees, ascending.
    theory : str
    modes : int
    """

    base: Manipulator
    axes: tuple[tuple[float, ...], ...]
    theory: Theory = "timoshenko"
    modes: int = 4

    def postures(self) -> np.ndarray:
        """Every posture of the grid, shape (P, n - 1), theta_3 varying fastest."""
        grids = np.meshgrid(*[np.asarray(a) for a in self.axes], indexing="ij")
        return np.stack([g.reshape(-1) for g in grids], axis=-1)

    def blocks(self) -> list[tuple[tuple[float, ...], ...]]:
        """The postures in blocks of :data:`BLOCK`."""
        p = [tuple(float(x) for x in row) for row in self.postures()]
        return [tuple(p[i : i + BLOCK]) for i in range(0, len(p), BLOCK)]


@dataclass(frozen=True)
class PostureMapData:
    """What :func:`posture_map` returns.

    Attributes
    ----------
    spec : PostureMapSpec
    frequencies_hz : ndarray, shape (*grid, modes)
        NaN where a block failed.
    failures : tuple of Failure
    solve_time_s : float
    """

    spec: PostureMapSpec
    frequencies_hz: np.ndarray
    failures: tuple[Failure, ...]
    solve_time_s: float


def posture_map(spec: PostureMapSpec, *, run: Runner | None = None) -> PostureMapData:
    """The first ``modes`` exact frequencies at every posture of the grid."""
    run = run or serial_runner()
    blocks = spec.blocks()
    outcomes = run([PostureSweepTask(spec.base, b, spec.theory, spec.modes) for b in blocks])
    parts = [
        o.frequencies_hz
        if isinstance(o, PostureSweepResult)
        else np.full((len(b), spec.modes), np.nan)
        for o, b in zip(outcomes, blocks, strict=True)
    ]
    shape = tuple(len(a) for a in spec.axes)
    f = np.concatenate(parts).reshape(*shape, spec.modes)
    return PostureMapData(
        spec=spec,
        frequencies_hz=f,
        failures=failures(outcomes),
        solve_time_s=float(sum(getattr(o, "elapsed_s", 0.0) for o in outcomes)),
    )


def _axis(r: StudyReader, t: Mapping[str, Any], name: str, default: list) -> tuple[float, ...]:
    v = t.get(name, default)
    key = f"{KEY}.{name}"
    allowed = "[first, last, count]: finite angles in degrees, first < last, count in 2..721"
    if not (isinstance(v, list) and len(v) == 3):
        raise r.fail(key, repr(v), allowed)
    lo, hi, n = v
    ok = (
        all(isinstance(x, int | float) and not isinstance(x, bool) for x in (lo, hi))
        and math.isfinite(lo)
        and math.isfinite(hi)
        and lo < hi
        and isinstance(n, int)
        and not isinstance(n, bool)
        and 2 <= n <= 721
    )
    if not ok:
        raise r.fail(key, repr(v), allowed)
    return tuple(float(x) for x in np.linspace(lo, hi, n))


def parse(r: StudyReader, t: Mapping[str, Any], ctx: ParseContext) -> PostureMapSpec:
    """The ``[posture_map]`` table of a study file."""
    base = r.case(t, KEY)
    if base.n_links not in (2, 3):
        raise r.fail(f"{KEY}.case", f"an arm of {base.n_links} links", "an arm of 2 or 3 links")
    n = 73 if base.n_links == 2 else 37
    axes = [_axis(r, t, "theta_2", [-180, 180, n])]
    if base.n_links == 3:
        axes.append(_axis(r, t, "theta_3", [-180, 180, n]))
    elif "theta_3" in t:
        raise r.fail(f"{KEY}.theta_3", repr(t["theta_3"]), "nothing: a two-link arm has no theta_3")
    return PostureMapSpec(
        base=base,
        axes=tuple(axes),
        theory=r.choice(t, "theory", KEY, THEORIES, "timoshenko"),
        modes=r.integer(t, "modes", KEY, min(4, ctx.modes), 1),
    )


def _mirrored(spec: PostureMapSpec) -> bool:
    return all(
        np.allclose(np.asarray(a), -np.asarray(a)[::-1], rtol=0, atol=1e-12) for a in spec.axes
    )


def checks(data: PostureMapData) -> list[Check]:
    """Mirror postures (every angle negated) have equal frequencies, if the grid has them."""
    s = data.spec
    if not _mirrored(s):
        return []
    f = data.frequencies_hz
    mirror = f[tuple(slice(None, None, -1) for _ in s.axes)]
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(f - mirror) / np.abs(mirror)
    p = s.postures().reshape(*f.shape[:-1], -1)
    values = [
        (float(rel[i]), f"({', '.join(f'{a:g}' for a in p[i[:-1]])}), mode {i[-1] + 1}")
        for i in np.ndindex(*rel.shape)
        if f[i] > 0
    ]
    v, w, n = worst(values, largest=True)
    return [
        Check(
            study=KEY,
            name="Mirror postures have the same frequencies",
            quantity="max |f(theta) - f(-theta)| / f over the map",
            sense="<=",
            tolerance=MIRROR_TOL,
            reason="a posture and its mirror image are the same structure reflected, so their "
            "natural frequencies are equal exactly (tests/analytic/test_exact_properties.py "
            "checks the same invariance); slack: 1000 x the exact solver's root accuracy",
            value=v,
            worst_case=w,
            compared=n,
            failures=explain(data.failures),
        )
    ]


def tables(data: PostureMapData) -> list[Table]:
    """Range of each mode over the map (shown), every posture (data)."""
    s = data.spec
    f = data.frequencies_hz.reshape(-1, s.modes)
    p = s.postures()
    rows = []
    for k in range(s.modes):
        col = f[:, k]
        if not np.isfinite(col).any():
            rows.append((k + 1, math.nan, "–", math.nan, "–", math.nan))
            continue
        i_lo, i_hi = int(np.nanargmin(col)), int(np.nanargmax(col))
        where = lambda i: "(" + ", ".join(f"{a:g}" for a in p[i]) + ")"  # noqa: E731
        rows.append(
            (
                k + 1,
                cell(col[i_lo]),
                where(i_lo),
                cell(col[i_hi]),
                where(i_hi),
                cell(col[i_hi] / col[i_lo]) if col[i_lo] > 0 else math.nan,
            )
        )
    angle_cols = tuple(f"theta_{i + 2} deg" for i in range(p.shape[1]))
    return [
        Table(
            key="posture_map_range",
            title="Range of each frequency over the postures",
            columns=("mode", "lowest Hz", "at", "highest Hz", "at", "highest / lowest"),
            rows=tuple(rows),
            formats=("d", ".6g", "", ".6g", "", ".4g"),
            caption="Over every posture of the map (angles in degrees).",
        ),
        Table(
            key="posture_map_all",
            title="Frequencies (Hz) at every posture",
            columns=(*angle_cols, *(f"mode {k + 1}" for k in range(s.modes))),
            rows=tuple((*(cell(a) for a in p[i]), *(cell(x) for x in f[i])) for i in range(len(p))),
            formats=(*("g" for _ in angle_cols), *(".8g" for _ in range(s.modes))),
            show=False,
        ),
    ]


def plot(data: PostureMapData) -> Figure:
    """Two links: f_k against theta_2; three links: one heat map per mode."""
    s = data.spec
    f = data.frequencies_hz
    if len(s.axes) == 1:
        fig = plotting.new_figure(7.0, 3.8)
        ax = fig.subplots()
        x = np.asarray(s.axes[0])
        for k in range(s.modes):
            ax.plot(x, f[:, k], color=plotting.COLOURS[k % 10], lw=1.4, label=f"mode {k + 1}")
        ax.set_yscale("log")
        ax.set_xlabel("theta_2 (deg)")
        ax.set_ylabel("frequency (Hz)")
        ax.set_xticks(np.arange(-180, 181, 45))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"{s.base.name} ({s.theory}): frequencies against theta_2", fontsize=9)
        return fig
    cols = min(s.modes, 2)
    rows = math.ceil(s.modes / cols)
    fig = plotting.new_figure(4.4 * cols, 3.7 * rows)
    axes = fig.subplots(rows, cols, squeeze=False)
    t2, t3 = np.asarray(s.axes[0]), np.asarray(s.axes[1])
    for ax in axes.flat[s.modes :]:
        ax.set_axis_off()
    for k in range(s.modes):
        ax = axes.flat[k]
        im = ax.pcolormesh(t3, t2, f[:, :, k], shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label="Hz", shrink=0.9)
        ax.set_title(f"mode {k + 1}", fontsize=9)
        ax.set_xlabel("theta_3 (deg)", fontsize=8)
        ax.set_ylabel("theta_2 (deg)", fontsize=8)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    fig.suptitle(f"{s.base.name} ({s.theory}): frequencies over the postures", fontsize=10)
    return fig


def section(data: PostureMapData, checks_: Sequence[Check]) -> SectionPlan:
    """The range table and the map."""
    s = data.spec
    grid = " x ".join(f"{len(a)}" for a in s.axes)
    ranges = "; ".join(
        f"theta_{i + 2} from {a[0]:g} to {a[-1]:g} deg" for i, a in enumerate(s.axes)
    )
    return SectionPlan(
        text=f"{s.base.name}: the first {s.modes} exact frequencies ({s.theory}) on a "
        f"{grid} grid of postures ({ranges}), from analytic.sweep (the theta_1 of the case "
        "does not change them).",
        tables=tuple(tables(data)),
        figures=(
            FigurePlan(
                "posture_map",
                "Frequencies over the postures",
                "Exact frequencies at every posture of the grid.",
                lambda: plot(data),
            ),
        ),
    )


STUDY = Study(
    key=KEY,
    title=TITLE,
    part="results",
    order=60,
    keys=("case", "theta_2", "theta_3", "theory", "modes"),
    parse=parse,
    run=lambda spec, run=None: posture_map(spec, run=run),
    planned=lambda spec: len(spec.blocks()),
    checks=checks,
    section=section,
)
