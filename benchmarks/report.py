"""The benchmark report: figures (matplotlib, Agg), Markdown, JSON and the printed summary.

Every function here takes the suite's results (plain dicts, as :func:`benchmarks.suite.run`
returns them) and returns a Figure or text; :func:`write` puts them in a folder.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from benchmarks import before_after, exact_costs, startup
from benchmarks.timing import ms

#: Errors at or below this are drawn on it (a log axis cannot show 0; the reference itself is
#: only good to its cross-check, printed beside the figure).
ERROR_FLOOR = 1e-16

_SERIES_STYLE = {
    "exact (dynamic-stiffness)": ("#1f77b4", "o"),
    "exact (paper)": ("#17becf", "s"),
    "fem": ("#d62728", "^"),
    "exudyn": ("#2ca02c", "D"),
}

#: The targets of the summary table: the exact solver's 10 modes of the three-link arm (with
#: shapes) and 200 modes of the ten-link chain, medians, in ms; cost exponents; posture-map
#: throughput on two processes. The first two and the last are what a compiled evaluation
#: engine would reach; the numpy engine reports its distance to them.
TARGETS = {
    "exact_ms": 1.0,
    "chain_200_modes_ms": 100.0,
    "links_exponent": 1.0,
    "fem_exponent": 1.1,
    "parallel_postures_per_s": 10_000.0,
}

#: Which evaluation engine the exact solver runs on, for the compile-time row.
ENGINE = "numpy (no compiled kernels: nothing is compiled at install or on the first call)"


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def work_precision_figure(wp: dict[str, Any]) -> Figure:
    """Worst relative error of the first frequencies against wall time, one panel a case."""
    cases = wp["cases"]
    postures = sorted({tuple(c["posture_deg"]) for c in cases}, key=cases_order(cases))
    theories = list(dict.fromkeys(c["theory"] for c in cases))
    fig = _figure(5.2 * len(theories), 4.2 * len(postures))
    axes = fig.subplots(len(postures), len(theories), squeeze=False, sharex=True, sharey=True)
    for case in cases:
        ax = axes[postures.index(tuple(case["posture_deg"]))][theories.index(case["theory"])]
        for series in _SERIES_STYLE:
            pts = [p for p in case["points"] if p["series"] == series and p["failed"] is None]
            if not pts:
                continue
            colour, marker = _SERIES_STYLE[series]
            t = np.array([p["timing"]["median_s"] for p in pts])
            lo = t - np.array([p["timing"]["min_s"] for p in pts])
            hi = np.array([p["timing"]["max_s"] for p in pts]) - t
            err = np.maximum([p["error"] for p in pts], ERROR_FLOOR)
            ax.errorbar(
                t,
                err,
                xerr=[lo, hi],
                color=colour,
                marker=marker,
                ms=5,
                lw=1.2,
                capsize=2,
                label=series,
            )
        for target, style in (
            (wp["targets"]["exact"], ":"),
            (wp["targets"]["fem"], "--"),
            (wp["targets"]["exudyn"], "-."),
        ):
            ax.axhline(target, color="0.5", lw=0.8, ls=style)
        floor = case["reference"]["methods_differ"]
        ax.axhspan(ERROR_FLOOR / 2, max(floor, ERROR_FLOOR), color="0.9", zorder=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(
            f"theta = ({case['posture_deg'][0]:g}, {case['posture_deg'][1]:g}) deg, "
            f"{case['theory']}",
            fontsize=10,
        )
        ax.grid(True, which="major", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("wall time of one solve (s), median, min-max bars")
    for row in axes:
        row[0].set_ylabel(f"worst relative error, first {wp['modes']} frequencies")
    axes[0][0].legend(fontsize=8, loc="lower left")
    fig.suptitle(
        "Work-precision, three-link arm (dotted 1e-9, dashed 1e-6, dash-dot 1e-4; grey: "
        "below the two exact methods' difference)",
        fontsize=10,
    )
    return fig


def cases_order(cases: list[dict[str, Any]]):
    """Sort key keeping the postures in the order the study ran them."""
    order = list(dict.fromkeys(tuple(c["posture_deg"]) for c in cases))
    return order.index


def _curve(ax, x, rows, fit: dict[str, Any], *, xlabel: str, title: str) -> None:
    t = np.array([r["timing"]["median_s"] for r in rows])
    lo = t - np.array([r["timing"]["min_s"] for r in rows])
    hi = np.array([r["timing"]["max_s"] for r in rows]) - t
    x = np.asarray(x, float)
    ax.errorbar(x, t, yerr=[lo, hi], marker="o", ms=4, lw=1.2, capsize=2, label="median")
    p = fit.get("exponent_upper")
    upper = x >= fit["fit_from"]
    if p is not None and upper.sum() >= 2:
        c = np.polyfit(np.log(x[upper]), np.log(t[upper]), 1)
        xs = np.geomspace(x[upper].min(), x[upper].max(), 20)
        ax.plot(xs, np.exp(np.polyval(c, np.log(xs))), "k--", lw=1, label=f"fit, p = {p:.2f}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("wall time (s)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8)


def scaling_figure(sc: dict[str, Any]) -> Figure:
    """The three cost curves with their fitted upper-part slopes."""
    fig = _figure(15.0, 4.2)
    ax = fig.subplots(1, 3)
    links, modes, fem = sc["links"], sc["modes"], sc["fem"]
    _curve(
        ax[0],
        [r["links"] for r in links["rows"]],
        links["rows"],
        links,
        xlabel="links",
        title=f"exact solver, {links['modes']} modes, random postures",
    )
    _curve(
        ax[1],
        [r["modes"] for r in modes["rows"]],
        modes["rows"],
        modes,
        xlabel="modes",
        title=f"exact solver, {modes['links']}-link chain",
    )
    _curve(
        ax[2],
        [r["n_dof"] for r in fem["rows"]],
        fem["rows"],
        fem,
        xlabel="DOFs",
        title=f"fem, three-link arm, {fem['modes']} modes",
    )
    return fig


def sweep_figure(sw: dict[str, Any]) -> Figure:
    """The posture map: the first and the last computed frequency over (theta_2, theta_3)."""
    f = np.asarray(sw["frequencies_hz"])
    a = np.asarray(sw["grid_deg"])
    fig = _figure(11.0, 4.4)
    axes = fig.subplots(1, 2)
    for ax, k in zip(axes, (0, f.shape[2] - 1), strict=True):
        im = ax.pcolormesh(a, a, f[:, :, k].T, shading="nearest", cmap="viridis")
        ax.set_xlabel("theta_2 (deg)")
        ax.set_ylabel("theta_3 (deg)")
        ax.set_title(f"f_{k + 1} (Hz)", fontsize=10)
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax)
    s, p = sw["serial"]["postures_per_s"]["median"], sw["parallel"]["postures_per_s"]["median"]
    fig.suptitle(
        f"Posture map of the three-link arm, {sw['postures']} postures, {sw['theory']}: "
        f"{s:.0f} postures/s serial, {p:.0f} on {sw['jobs']} processes",
        fontsize=10,
    )
    return fig


def profile_figure(pr: dict[str, Any]) -> Figure | None:
    """Own time in library kernels and elsewhere, fem before and after the fix."""
    ba = pr.get("before_after") or {}
    if "before" not in ba or ba["before"].get("profile") is None:
        return None
    fig = _figure(7.5, 3.4)
    ax = fig.subplots()
    names = ("before", "after")
    p = [ba[n]["profile"] for n in names]
    kernel = np.array([x["kernel_s"] for x in p])
    sparse = np.array([x["sparse_s"] for x in p])
    other = np.array([x["total_s"] for x in p]) - kernel - sparse
    ax.barh(names, kernel, color="#1f77b4", label="LAPACK, ARPACK, SuperLU, M products")
    ax.barh(names, sparse, left=kernel, color="#9467bd", label="scipy.sparse conversions")
    ax.barh(names, other, left=kernel + sparse, color="#ff7f0e", label="everything else")
    for y, total in enumerate(kernel + sparse + other):
        ax.text(total, y, f" {total:.3g} s", va="center", fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0.0, 1.15 * float(np.max(kernel + sparse + other)))
    ax.set_xlabel("own time in the profiled call (s)")
    ax.set_title(ba["label"], fontsize=9)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
    return fig


# ---------------------------------------------------------------------------------------------
# numbers for the summary


def _s(seconds: float) -> str:
    if seconds < 1.0:
        return ms(seconds)
    return f"{seconds:.3g} s"


def _spread(t: dict[str, Any]) -> str:
    return f"{_s(t['median_s'])} [{_s(t['min_s'])} - {_s(t['max_s'])}]"


def _fmt(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def summary_rows(results: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(quantity, measured, target, met?) rows of the headline table."""
    rows: list[tuple[str, str, str, str]] = []
    if results.get("startup"):
        rows += startup.summary_rows(results["startup"])
    if results.get("before_after"):
        rows += before_after.summary_rows(results["before_after"])
    wp = results.get("work_precision")
    if wp:
        times = [
            c["exact_default"]["timing"]["median_s"]
            for c in wp["cases"]
            if c["exact_default"]["failed"] is None
        ]
        worst = max(times, default=math.nan)
        rows.append(
            (
                f"exact, {wp['modes']} modes, three-link arm (slowest case)",
                f"{ms(worst)} (cases {', '.join(ms(t) for t in times)})",
                f"<= {TARGETS['exact_ms']:g} ms",
                _yes(worst <= TARGETS["exact_ms"] * 1e-3),
            )
        )
        rows.append(("exact solver's compile time, fresh install / cached", ENGINE, "-", "-"))
        for key, what in (
            ("fem_over_exact", f"fem at {wp['targets']['fem']:.0e}"),
            ("exudyn_over_exact", f"exudyn at {wp['targets']['exudyn']:.0e}"),
        ):
            s = wp["summary"][key]
            rows.append(
                (
                    f"exact at {wp['targets']['exact']:.0e} vs {what}: times faster",
                    "-" if s is None else f"{s['median']:.3g} [{s['min']:.3g} - {s['max']:.3g}]",
                    "(ratio to report)",
                    "-",
                )
            )
    if results.get("exact_costs"):
        rows += exact_costs.summary_rows(results["exact_costs"], targets=TARGETS)
    sc = results.get("scaling")
    if sc:
        links, modes, fem = sc["links"], sc["modes"], sc["fem"]
        rows.append(
            (
                f"exact vs links: exponent >= {links['fit_from']:g} links (all)",
                f"{_fmt(links['exponent_upper'])} ({_fmt(links['exponent'])})",
                f"<= {TARGETS['links_exponent']:g}",
                _yes(_le(links["exponent_upper"], TARGETS["links_exponent"])),
            )
        )
        at_200 = [r for r in modes["rows"] if r["modes"] == 200]
        if at_200:
            t200 = at_200[0]["timing"]["median_s"]
            rows.append(
                (
                    f"exact, 200 modes, {modes['links']}-link chain",
                    ms(t200),
                    f"<= {TARGETS['chain_200_modes_ms']:g} ms",
                    _yes(t200 <= TARGETS["chain_200_modes_ms"] * 1e-3),
                )
            )
        rows.append(
            (
                f"exact vs modes: exponent >= {modes['fit_from']:g} modes (all)",
                f"{_fmt(modes['exponent_upper'])} ({_fmt(modes['exponent'])})",
                "(to report)",
                "-",
            )
        )
        rows.append(
            (
                f"fem vs DOFs: exponent >= {fem['fit_from']:.0e} DOFs (all)",
                f"{_fmt(fem['exponent_upper'])} ({_fmt(fem['exponent'])})",
                f"<= {TARGETS['fem_exponent']:g}",
                _yes(_le(fem["exponent_upper"], TARGETS["fem_exponent"])),
            )
        )
    sw = results.get("sweeps")
    if sw:
        s = sw["serial"]["postures_per_s"]["median"]
        p = sw["parallel"]["postures_per_s"]["median"]
        rows.append(
            (
                f"posture map ({sw['modes']} frequencies), serial",
                f"{s:.4g} postures/s",
                "-",
                "-",
            )
        )
        rows.append(
            (
                f"posture map, {sw['jobs']} processes ({sw['speed_up']['median']:.2f}x serial)",
                f"{p:.4g} postures/s",
                f">= {TARGETS['parallel_postures_per_s']:g} postures/s",
                _yes(p >= TARGETS["parallel_postures_per_s"]),
            )
        )
    rows += distributed_rows(results.get("distributed"))
    pr = results.get("profile")
    if pr and "speed_up" in (pr.get("before_after") or {}):
        ba = pr["before_after"]
        rows.append(
            (
                f"profile fix, fem {ba['workload']['setting']['elements']} el/link: before / after",
                f"{_s(ba['before']['median_s'])} / {_s(ba['after']['median_s'])} "
                f"({ba['speed_up']['median']:.2f}x faster)",
                "-",
                "-",
            )
        )
    return rows


def distributed_rows(dd: dict[str, Any] | None) -> list[tuple[str, str, str, str]]:
    """Summary rows of the dask section: throughput a cluster size, dask's cost a task."""
    if not dd:
        return []
    if not dd.get("available"):
        return [("posture map on dask.distributed", "not run: " + dd["reason"], "-", "-")]
    t = dd["timings"]
    rows = [
        (
            f"posture map ({dd['modes']} frequencies), in this process (before dask)",
            f"{t['serial']['postures_per_s']['median']:.4g} postures/s",
            "-",
            "-",
        )
    ]
    for name in t:
        if name == "serial":
            continue
        up = dd["speed_up"][f"{name} over serial"]["median"]
        rows.append(
            (
                f"posture map on dask, LocalCluster of {name} ({up:.2f}x in-process)",
                f"{t[name]['postures_per_s']['median']:.4g} postures/s",
                "(to report)",
                "-",
            )
        )
    rows.append(
        (
            "dask maps equal the serial map",
            "bitwise" if dd["bitwise_equal"] else "NO: they differ",
            "bitwise",
            _yes(dd["bitwise_equal"]),
        )
    )
    rows.append(
        (
            "dask: cost a task (batch) / a lone task / a chunk of run_grid",
            f"{ms(dd['task']['per_task_s'])} / {ms(dd['task']['latency_s'])} / "
            f"{ms(dd['chunk']['per_chunk_s'])}",
            "(to report)",
            "-",
        )
    )
    return rows


def _le(x: float | None, bound: float) -> bool | None:
    return None if x is None else x <= bound


def _yes(ok: bool | None) -> str:
    return "-" if ok is None else ("yes" if ok else "NO")


def summary_text(results: dict[str, Any]) -> str:
    """The short table printed at the end of a run."""
    rows = summary_rows(results)
    if not rows:
        return "no section was run"
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    w2 = max(len(r[2]) for r in rows)
    lines = [f"{'quantity':<{w0}}  {'measured':<{w1}}  {'target':<{w2}}  met"]
    lines += [f"{a:<{w0}}  {b:<{w1}}  {c:<{w2}}  {d}" for a, b, c, d in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Markdown


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _work_precision_md(wp: dict[str, Any]) -> list[str]:
    t = wp["targets"]
    out = [
        "## Work-precision (three-link arm)",
        "",
        f"Worst relative error of the first {wp['modes']} frequencies against the wall time of "
        "one `solve` (median after a warm-up, min-max in brackets). The reference is the "
        "exact solver at its tightest tolerance (dynamic stiffness), cross-checked against the "
        "paper method at the same tolerance. "
        + (
            "The exact solver's tolerance `rtol` is varied."
            if wp["exact_rtol_supported"]
            else "The installed `analytic.solve` takes no `rtol`: the exact solver is timed at "
            "its default accuracy only."
        ),
        "",
        "![work-precision](figures/work_precision.png)",
        "",
        f"Ratios: the cheapest exact setting with error <= {t['exact']:.0e}, the smallest fem "
        f"mesh with error <= {t['fem']:.0e} and the smallest exudyn mesh with error <= "
        f"{t['exudyn']:.0e} (bisected between the meshes of the curve), timed interleaved "
        "round after round; the ratio is taken round by round (median [min - max]).",
        "",
    ]
    rows = []
    for c in wp["cases"]:
        r = c["ratios"]
        lab, err, tim = r["labels"], r["errors"], r["timings"]

        def cell(key: str, r=r, lab=lab, err=err, tim=tim) -> str:
            if lab[key] is None:
                return "not reached"
            return (
                f"{lab[key]}: {_s(tim[key]['median_s'])}, err {err[key]:.1e}"
                if key in tim
                else f"{lab[key]}, err {err[key]:.1e}"
            )

        def rat(key: str, r=r) -> str:
            x = r[key]
            return "-" if x is None else f"{x['median']:.3g} [{x['min']:.3g} - {x['max']:.3g}]"

        rows.append(
            [
                f"({c['posture_deg'][0]:g}, {c['posture_deg'][1]:g})",
                c["theory"],
                f"{c['reference']['methods_differ']:.1e}",
                cell("exact"),
                cell("fem"),
                cell("exudyn"),
                rat("fem_over_exact"),
                rat("exudyn_over_exact"),
            ]
        )
    out += _table(
        [
            "theta (deg)",
            "theory",
            "DS vs paper",
            f"exact at {t['exact']:.0e}",
            f"fem at {t['fem']:.0e}",
            f"exudyn at {t['exudyn']:.0e}",
            "fem / exact",
            "exudyn / exact",
        ],
        rows,
    )
    failed = [
        (c, p) for c in wp["cases"] for p in [c["exact_default"], *c["points"]] if p["failed"]
    ]
    if failed:
        out += ["", f"Settings the solver refused ({len(failed)}; left out of the figure):", ""]
        out += [
            f"- theta = ({c['posture_deg'][0]:g}, {c['posture_deg'][1]:g}) deg, {c['theory']}, "
            f"{p['label']}: {p['failed']}"
            for c, p in failed
        ]
    out += ["", "Every point of the figure:", ""]
    for c in wp["cases"]:
        out += [
            f"<details><summary>theta = ({c['posture_deg'][0]:g}, {c['posture_deg'][1]:g}) deg, "
            f"{c['theory']}</summary>",
            "",
        ]
        pts = [c["exact_default"], *c["points"]]
        out += _table(
            ["setting", "worst error", "mode", "time, median [min - max]", "repeats"],
            [
                [
                    p["label"] + (" (default)" if i == 0 else ""),
                    f"{p['error']:.2e}",
                    str(p["worst_mode"]),
                    _spread(p["timing"]),
                    str(p["timing"]["repeats"]),
                ]
                if p["failed"] is None
                else [p["label"], "failed", "-", p["failed"].replace("|", "/"), "-"]
                for i, p in enumerate(pts)
            ],
        )
        out += ["", "</details>", ""]
    return out


def _scaling_md(sc: dict[str, Any]) -> list[str]:
    links, modes, fem = sc["links"], sc["modes"], sc["fem"]
    out = [
        "## Scaling",
        "",
        f"Theory {sc['theory']}; exponents p of t ~ x^p by least squares in log-log, over the "
        "upper part of each curve (where fixed costs no longer hide the growth) and over all "
        "its points.",
        "",
        "![scaling](figures/scaling.png)",
        "",
        f"**Exact solver against links** ({links['modes']} modes; chains of the three-link "
        "arm's links, rigid joints at seeded random angles in (-150, 150) deg): p = "
        f"{_fmt(links['exponent_upper'])} over >= {links['fit_from']:g} links, "
        f"{_fmt(links['exponent'])} over all.",
        "",
    ]
    out += _table(
        ["links", "time, median [min - max]", "repeats"],
        [
            [str(r["links"]), _spread(r["timing"]), str(r["timing"]["repeats"])]
            for r in links["rows"]
        ],
    )
    out += [
        "",
        f"**Exact solver against modes** ({modes['links']}-link chain of "
        "tests/analytic/test_many_modes.py, L/h 5 to 500): p = "
        f"{_fmt(modes['exponent_upper'])} over >= {modes['fit_from']:g} modes, "
        f"{_fmt(modes['exponent'])} over all.",
        "",
    ]
    out += _table(
        ["modes", "time, median [min - max]", "repeats"],
        [
            [str(r["modes"]), _spread(r["timing"]), str(r["timing"]["repeats"])]
            for r in modes["rows"]
        ],
    )
    out += [
        "",
        f"**fem against DOFs** (three-link arm at theta = ({fem['posture_deg'][0]:g}, "
        f"{fem['posture_deg'][1]:g}) deg, {fem['modes']} modes): p = "
        f"{_fmt(fem['exponent_upper'])} over >= {fem['fit_from']:.0e} DOFs, "
        f"{_fmt(fem['exponent'])} over all.",
        "",
    ]
    rows = []
    prev = None
    for r in fem["rows"]:
        local = "-"
        if prev is not None:
            slope = math.log(r["timing"]["median_s"] / prev[1]) / math.log(r["n_dof"] / prev[0])
            local = f"{slope:.2f}"
        rows.append(
            [
                str(r["n_dof"]),
                str(r["elements"]),
                r["eigen_path"],
                _spread(r["timing"]),
                f"{1e6 * r['timing']['median_s'] / r['n_dof']:.3g}",
                local,
                str(r["timing"]["repeats"]),
            ]
        )
        prev = (r["n_dof"], r["timing"]["median_s"])
    out += _table(
        [
            "DOFs",
            "el/link",
            "eigen path",
            "time, median [min - max]",
            "us/DOF",
            "local slope",
            "repeats",
        ],
        rows,
    )
    return out


def _sweeps_md(sw: dict[str, Any]) -> list[str]:
    s, p = sw["serial"], sw["parallel"]
    a = sw["grid_deg"]
    step = a[1] - a[0] if len(a) > 1 else 0
    out = [
        "## Posture map",
        "",
        f"The first {sw['modes']} frequencies ({sw['theory']}, `analytic.sweep`) of the "
        f"three-link arm on a {len(a)} x {len(a)} grid of (theta_2, theta_3), {a[0]:g} to "
        f"{a[-1]:g} deg in steps of {step:g} ({sw['postures']} postures). Serial: in this "
        f"process. Parallel: a pool of {sw['jobs']} spawned processes, one BLAS thread each, "
        f"the grid in chunks; started and warmed before timing (start-up "
        f"{_s(sw['pool_start_s'])}, not included). Serial and parallel passes interleaved, "
        f"{s['repeats']} rounds; the two maps agree to {sw['max_difference']:.1e}.",
        "",
    ]
    out += _table(
        ["", "whole map, median [min - max]", "postures/s, median [min - max]"],
        [
            [
                name,
                _spread(t),
                f"{t['postures_per_s']['median']:.4g} [{t['postures_per_s']['min']:.4g} - "
                f"{t['postures_per_s']['max']:.4g}]",
            ]
            for name, t in (("serial", s), (f"{sw['jobs']} processes", p))
        ],
    )
    su = sw["speed_up"]
    out += [
        "",
        f"Speed-up, round by round: {su['median']:.2f} [{su['min']:.2f} - {su['max']:.2f}].",
        "",
        "![posture map](figures/sweep.png)",
    ]
    return out


def distributed_markdown(dd: dict[str, Any]) -> list[str]:
    """The Markdown section of the dask benchmark (:mod:`benchmarks.dask_sweeps`)."""
    out = ["## Posture map on dask.distributed", ""]
    if not dd.get("available"):
        return [*out, f"Not run: {dd['reason']}."]
    a = dd["grid_deg"]
    out += [
        f"The posture map of the section before ({len(a)} x {len(a)} = {dd['postures']} "
        f"postures, {dd['modes']} frequencies) by `validation.distributed.run_grid` on a "
        f"LocalCluster (loopback, one thread a worker process) of each size, in chunks of "
        f"{dd['chunk_size']} points ({dd['chunks']} chunks), interleaved round by round with "
        "the same map in this process (`run_serial`, the reference). Clusters started and "
        "warmed before timing (start-up: "
        + ", ".join(f"{k} {_s(v)}" for k, v in dd["start_s"].items())
        + "). Every map equals the serial one "
        + ("bitwise." if dd["bitwise_equal"] else "**not** bitwise: a bug.")
        + " On a 2-core machine shared with other jobs, a second worker gains only the core "
        "the others leave free (their load is in the header).",
        "",
    ]
    out += _table(
        ["", "whole map, median [min - max]", "postures/s, median", "speed-up over serial"],
        [
            [
                name,
                _spread(t),
                f"{t['postures_per_s']['median']:.4g}",
                "1"
                if name == "serial"
                else f"{dd['speed_up'][f'{name} over serial']['median']:.2f}",
            ]
            for name, t in dd["timings"].items()
        ],
    )
    task, chunk, note = dd["task"], dd["chunk"], dd["note"]
    out += [
        "",
        "What dask costs (2-worker cluster): a no-op task "
        f"{ms(task['per_task_s'])} each in a batch (scheduler, transfer and bookkeeping, "
        f"tasks kept queued), {ms(task['latency_s'])} for one alone (round trip); "
        f"`run_grid` {ms(chunk['per_chunk_s'])} a chunk besides its solves ({chunk['chunks']} "
        "chunks returning zeros at once).",
        "",
        "**On a cluster.** A worker's throughput is a core's "
        f"({note['rate_per_core']:.4g} postures/s here) times solves / (solves + dask's cost a "
        f"chunk): a chunk of {dd['chunk_size']} postures is {_s(note['chunk_solve_s'])} of "
        f"solves against {ms(chunk['per_chunk_s'])}, {100 * note['efficiency']:.1f} %; "
        f"chunks of {note['chunk_for_99_percent']} postures keep dask at 1 %. The client and "
        "scheduler serve one chunk at a time, so W workers scale linearly while W x the cost "
        f"a chunk stays below a chunk's solves: up to about "
        f"{note['workers_before_scheduler_bound']:.0f} workers at this chunk size, ten times "
        "more with chunks ten times larger (the default is up to 1024 points). A faster "
        "solver shortens the solves and needs larger chunks for the same share. The grid is "
        "sent to each worker once; a task carries two integers, a result 8 bytes a "
        "frequency.",
    ]
    return out


def _profile_rows(prof: dict[str, Any]) -> list[str]:
    total = prof["total_s"]
    kernel, sparse = prof["kernel_s"], prof["sparse_s"]
    other = total - kernel - sparse
    out = [
        f"Own time {total:.3g} s: {kernel:.3g} s ({100 * kernel / total:.0f} %) in LAPACK, "
        "ARPACK, SuperLU and the sparse products of the eigen iteration (kernel); "
        f"{sparse:.3g} s ({100 * sparse / total:.0f} %) in scipy.sparse's compiled format "
        f"conversions of the assembly (sparse); {other:.3g} s ({100 * other / total:.0f} %) "
        "everywhere else (Python and numpy).",
        "",
    ]
    out += _table(
        ["function", "calls", "own (s)", "cumulative (s)", "kind"],
        [
            [
                r["function"].replace("|", "/"),
                str(r["calls"]),
                f"{r['own_s']:.3f}",
                f"{r['cumulative_s']:.3f}",
                r["kind"] if r["kind"] != "other" else "",
            ]
            for r in prof["rows"]
        ],
    )
    if prof.get("fem"):
        out += ["", "In fem, by cumulative time:", ""]
        out += _table(
            ["function", "calls", "cumulative (s)"],
            [[r["function"], str(r["calls"]), f"{r['cumulative_s']:.3f}"] for r in prof["fem"]],
        )
    return out


def _profile_md(pr: dict[str, Any]) -> list[str]:
    sl = pr["slowest"]
    out = [
        "## Profile and fix",
        "",
        f"The slowest call the suite timed: **{sl['label']}** ({_s(sl['median_s'])} median). "
        "Its cProfile (one call):",
        "",
        *_profile_rows(sl["profile"]),
        "",
    ]
    target = pr.get("target")
    if target is None:
        return out
    out += [f"Compared before and after: **{target['label']}** ({target['why']}).", ""]
    ba = pr["before_after"]
    if "error" in ba:
        out += [f"The before/after comparison could not run: {ba['error']}", ""]
        return out
    su = ba["speed_up"]
    out += [
        f"Before: fem/ of commit `{ba['commit']}`; after: the working tree's fem/. Each a "
        "fresh process (warm-up on a small mesh, one timed call), before and after "
        f"alternating for {su['rounds']} rounds.",
        "",
    ]
    out += _table(
        ["", "time, median [min - max]"],
        [["before", _spread(ba["before"])], ["after", _spread(ba["after"])]],
    )
    out += [
        "",
        f"Speed-up, round by round: **{su['median']:.2f}x** [{su['min']:.2f} - {su['max']:.2f}].",
        "",
        "![profile](figures/profile.png)",
        "",
    ]
    for key in ("before", "after"):
        if ba[key].get("profile") is not None:
            out += [f"**Profile {key}:**", "", *_profile_rows(ba[key]["profile"]), ""]
    return out


def markdown(results: dict[str, Any]) -> str:
    """The whole report as Markdown."""
    meta = results["meta"]
    out = [
        "# flexmodes benchmarks",
        "",
        f"{meta['mode']} run of `python -m benchmarks`, {meta['date']}, commit "
        f"`{meta['commit']}`{' (working tree differs)' if meta['dirty'] else ''}; "
        f"{meta['cpu']}, {meta['cores']} cores; Python {meta['python']}, numpy "
        f"{meta['numpy']}, scipy {meta['scipy']}, exudyn {meta['exudyn']}; BLAS "
        f"{meta['blas']} by default. The suite took {_s(meta['elapsed_s'])}.",
        "",
        "Every time is the median of repeated calls after a warm-up, with the min-max spread; "
        "ratios come from calls interleaved round after round (A B A B ...), taken round by "
        "round, so that a slow spell of the machine cancels in them. Every call runs with one "
        "BLAS thread (the exact solver limits itself to one; fem and exudyn with two were "
        "slowed up to a thousandfold whenever another job held a core). The machine is "
        "shared: wide spreads are other jobs on its cores.",
        "",
    ]
    others = meta.get("other_jobs_cores") or {}
    if any(v is not None for v in others.values()):
        out += [
            "Cores kept busy by other processes during each section (mean; the machine has "
            f"{meta['cores']}): "
            + ", ".join(f"{k} {v:.2f}" for k, v in others.items() if v is not None)
            + ".",
            "",
        ]
    out += [
        "## Summary",
        "",
    ]
    out += _table(
        ["quantity", "measured", "target", "met"], [list(r) for r in summary_rows(results)]
    )
    out += [
        "",
        "Exact: the default `analytic.solve` (frequencies, mode shapes, axial shares), median "
        "of each posture and theory. Times faster: t_other / t_exact taken round by round from "
        "interleaved calls, the median over the cases with the smallest and largest case in "
        "brackets; below 1 the exact solver is the slower. Exponents: least-squares slope in "
        "log-log over the upper part of the curve, over all its points in brackets.",
        "",
    ]
    if results.get("startup"):
        out += [*_startup_md(results["startup"]), ""]
    if results.get("before_after"):
        out += [*before_after.markdown(results["before_after"]), ""]
    if results.get("work_precision"):
        out += [*_work_precision_md(results["work_precision"]), ""]
    if results.get("exact_costs"):
        out += [*exact_costs.markdown(results["exact_costs"], targets=TARGETS), ""]
    if results.get("scaling"):
        out += [*_scaling_md(results["scaling"]), ""]
    if results.get("sweeps"):
        out += [*_sweeps_md(results["sweeps"]), ""]
    if results.get("distributed"):
        out += [*distributed_markdown(results["distributed"]), ""]
    if results.get("profile"):
        out += [*_profile_md(results["profile"]), ""]
    return "\n".join(out).rstrip() + "\n"


def _startup_md(st: dict[str, Any]) -> list[str]:
    runs = f"median of {st['runs']} fresh processes"
    compared = (
        f", interleaved with the same runs of the source tree {st['before']}"
        if st.get("before")
        else ""
    )
    return [
        "## Start-up",
        "",
        f"`python -m flexmodes solve cases/{st['case']}.toml --solver S`, the whole process "
        f"(interpreter, imports, case, solve, printing), {runs}{compared}; modules compiled "
        "and cached by an untimed first run. CPU: user + system time of the process, the "
        "wall time it would take on idle cores. Printed: the solve's `elapsed_s` "
        "(docs/CASE_FORMAT.md).",
        "",
        startup.table(st),
    ]


def write(results: dict[str, Any], out: Path) -> Path:
    """Write ``report.md``, ``results.json`` and ``figures/*.png`` into ``out`` (replaced).

    The report is built in a sibling folder and moved into place, so an interrupted run leaves
    the previous report whole.
    """
    out = Path(out)
    staging = out.with_name(out.name + ".partial")
    if staging.exists():
        shutil.rmtree(staging)
    (staging / "figures").mkdir(parents=True)
    figures = {
        "work_precision": (results.get("work_precision"), work_precision_figure),
        "scaling": (results.get("scaling"), scaling_figure),
        "sweep": (results.get("sweeps"), sweep_figure),
        "profile": (results.get("profile"), profile_figure),
    }
    for name, (data, draw) in figures.items():
        if not data:
            continue
        fig = draw(data)
        if fig is not None:
            fig.savefig(staging / "figures" / f"{name}.png", dpi=110)
    (staging / "report.md").write_text(markdown(results), encoding="utf-8")
    (staging / "results.json").write_text(
        json.dumps(results, indent=1, allow_nan=True) + "\n", encoding="utf-8"
    )
    if out.exists():
        shutil.rmtree(out)
    staging.rename(out)
    return out
