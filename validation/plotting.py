"""Figures of the report (matplotlib, Agg): what several studies draw, and the rendering.

Every function takes results or arrays and returns a :class:`matplotlib.figure.Figure` drawn
on an Agg canvas; nothing touches pyplot's global state, so figures can be made in any
process without a display. :func:`figure_png` renders one to PNG bytes. The studies'
own figures are in their modules (:mod:`validation.studies`).

Names are data: a case name is drawn as plain text, never parsed as mathtext (a name such as
``$\\foo{x}$`` would otherwise fail inside matplotlib after all the computing), see
:func:`figure_png`.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.ticker import FixedFormatter, FuncFormatter

from flexmodes.model import Manipulator
from flexmodes.results import ModalResult
from validation.compare import WEAK_MAC, mac_matrix

#: One colour per mode (up to 10) and per thickening factor; tab10 is colour-blind tolerant
#: enough and keeps neighbours distinct.
COLOURS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure of ``width`` x ``height`` inches on an Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def log_scales(ax, *, x: bool = False, y: bool = True, base_x: float = 10) -> None:
    """Log scales where the axis has positive data; otherwise say there is none.

    A panel whose solves all failed has nothing positive to show, and a log axis over no
    data cannot be drawn.
    """
    lines = ax.get_lines()
    ys = (
        np.concatenate([np.asarray(ln.get_ydata(), float) for ln in lines])
        if lines
        else np.empty(0)
    )
    if not np.any(np.isfinite(ys) & (np.asarray(ys) > 0)):
        ax.text(
            0.5,
            0.5,
            "no data (see failed solves)",
            ha="center",
            va="center",
            transform=ax.transAxes,
            fontsize=8,
            color="0.4",
        )
        return
    if x:
        ax.set_xscale("log", base=base_x)
    if y:
        ax.set_yscale("log")


_CONTROL = re.compile(r"[\x00-\x09\x0b-\x1f\x7f-\x9f]")


def _plain(text: str) -> str:
    """``text`` with every ``$`` escaped, so that matplotlib never reads it as mathtext."""
    return text.replace("$", r"\$")


def _tick_labels(fig: Figure) -> set[int]:
    ids: set[int] = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in (*axis.get_major_ticks(), *axis.get_minor_ticks()):
                ids.update((id(tick.label1), id(tick.label2)))
    return ids


def figure_png(fig: Figure, *, dpi: int = 100) -> bytes:
    """The figure as PNG bytes, every text given to it drawn as plain text (no mathtext).

    Names are data: a title, label, legend entry or annotation is never parsed as mathtext,
    and neither is a tick label set as fixed text (categorical ticks such as case names).
    Tick labels that matplotlib's own formatters make (``10^-5`` on a log axis) keep their
    mathtext.
    """
    ticks = _tick_labels(fig)
    for text in fig.findobj(Text):
        if id(text) not in ticks:
            text.set_parse_math(False)
            # control characters of a name (escape sequences) have no glyph
            text.set_text(_CONTROL.sub("?", str(text.get_text())))
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            # tick labels given as text (set_ticklabels makes a fixed or function formatter)
            major, minor = axis.get_major_formatter(), axis.get_minor_formatter()
            if isinstance(major, FixedFormatter | FuncFormatter):
                axis.set_major_formatter(FuncFormatter(lambda x, pos, f=major: _plain(f(x, pos))))
            if isinstance(minor, FixedFormatter | FuncFormatter):
                axis.set_minor_formatter(FuncFormatter(lambda x, pos, f=minor: _plain(f(x, pos))))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def posture_text(angles: Sequence[float]) -> str:
    """``45, 90``."""
    return ", ".join(f"{a:g}" for a in angles)


def plot_mac(a: ModalResult, b: ModalResult, *, title: str | None = None) -> Figure:
    """The MAC matrix of ``a`` (rows) against ``b`` (columns) as a heat map with values."""
    mac = mac_matrix(a, b)
    ma, mb = mac.shape
    fig = new_figure(1.0 + 0.55 * mb, 0.8 + 0.5 * ma)
    ax = fig.subplots()
    im = ax.imshow(mac, vmin=0.0, vmax=1.0, cmap="Blues", aspect="auto")
    for i in range(ma):
        for j in range(mb):
            v = mac[i, j]
            text = "1" if v > 0.99995 else f"{v:.2f}".lstrip("0") if v < 1 else "1"
            ax.text(
                j,
                i,
                text,
                ha="center",
                va="center",
                fontsize=7,
                color="white" if v > 0.6 else "black",
            )
    ax.set_xticks(
        range(mb), [f"{j + 1}\n{f:.4g}" for j, f in enumerate(b.frequencies_hz)], fontsize=6
    )
    ax.set_yticks(
        range(ma), [f"{i + 1}: {f:.4g}" for i, f in enumerate(a.frequencies_hz)], fontsize=6
    )
    ax.set_xlabel(f"{b.solver} ({b.theory}): mode, Hz", fontsize=8)
    ax.set_ylabel(f"{a.solver} ({a.theory}): mode, Hz", fontsize=8)
    ax.set_title(title or f"MAC, {a.case} at ({posture_text(a.angles_deg[1:])})", fontsize=9)
    fig.colorbar(im, ax=ax, shrink=0.8, label="MAC")
    return fig


#: Deformation drawn: the largest displacement of a mode is this share of the arm's extent.
SHAPE_SCALE = 0.15


def shape_amplitude(result: ModalResult, fraction: float = SHAPE_SCALE) -> float:
    """The drawn size of a unit mode displacement, m: ``fraction`` of the arm's extent."""
    extent = float(np.ptp(result.points, axis=0).max()) or 1.0
    return fraction * extent


def _aligned(shape: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``shape`` with its sign flipped if that brings it closer to ``reference``."""
    return -shape if float(np.sum(shape * reference)) < 0 else shape


def _draw_arm(
    ax,
    arm: Manipulator,
    result: ModalResult,
    shape: np.ndarray | None,
    amp: float,
    *,
    colour: str,
    style: str = "-",
) -> None:
    pts = result.points
    links = result.link
    moved = pts if shape is None else pts + amp * shape
    for number in range(1, arm.n_links + 1):
        sel = links == number
        if shape is None:
            ax.plot(pts[sel, 0], pts[sel, 1], color="0.8", lw=3.0, solid_capstyle="round", zorder=1)
        else:
            ax.plot(moved[sel, 0], moved[sel, 1], color=colour, lw=1.6, ls=style, zorder=3)
    if shape is None or style != "-":
        return
    # joints at the start of each link, bodies at the end of each: on the deformed arm
    first = np.flatnonzero(np.r_[True, np.diff(links) != 0])
    last = np.r_[first[1:] - 1, len(links) - 1]
    for i, joint in enumerate(arm.joints):
        x, y = moved[first[i]]
        if joint.is_rigid:
            ax.plot(x, y, marker="o", ms=4.5, mfc="k", mec="white", mew=0.8, zorder=7)
        elif joint.is_pin:
            ax.plot(x, y, marker="o", ms=7, mfc="white", mec="k", mew=1.2, zorder=7)
        else:
            ax.plot(x, y, marker="o", ms=9, mfc="#fde0c5", mec="#c2410c", mew=1.6, zorder=7)
    for i, link in enumerate(arm.links):
        if link.tip_mass <= 0 and link.tip_inertia <= 0:
            continue
        x, y = moved[last[i]]
        payload = i == arm.n_links - 1
        ax.plot(
            x,
            y,
            marker="D" if payload else "s",
            ms=7 if payload else 8,
            color="#6d28d9" if payload else "#94a3b8",
            zorder=6,
        )


def _legend_handles(arm: Manipulator, compare: str | None, theory: str) -> list:
    from matplotlib.lines import Line2D

    h = [
        Line2D([], [], color="0.8", lw=3, label="undeformed"),
        Line2D([], [], color=COLOURS[0], lw=1.6, label=f"mode shape ({theory})"),
    ]
    if compare:
        h.append(
            Line2D([], [], color=COLOURS[3], lw=1.4, ls="--", label=f"MAC partner ({compare})")
        )
    h.append(Line2D([], [], ls="none", marker="^", ms=8, color="k", label="ground (shoulder)"))
    kinds = {("rigid" if j.is_rigid else "pin" if j.is_pin else "elastic") for j in arm.joints}
    if "rigid" in kinds:
        h.append(
            Line2D([], [], ls="none", marker="o", ms=4.5, mfc="k", mec="white", label="rigid joint")
        )
    if "elastic" in kinds:
        h.append(
            Line2D(
                [],
                [],
                ls="none",
                marker="o",
                ms=8,
                mfc="#fde0c5",
                mec="#c2410c",
                label="elastic joint (spring)",
            )
        )
    if "pin" in kinds:
        h.append(
            Line2D([], [], ls="none", marker="o", ms=7, mfc="white", mec="k", label="pinned joint")
        )
    if any(link.tip_mass > 0 or link.tip_inertia > 0 for link in arm.links[:-1]):
        h.append(
            Line2D([], [], ls="none", marker="s", ms=8, color="#94a3b8", label="joint body (motor)")
        )
    last = arm.links[-1]
    if last.tip_mass > 0 or last.tip_inertia > 0:
        h.append(Line2D([], [], ls="none", marker="D", ms=7, color="#6d28d9", label="payload"))
    return h


def plot_mode_shapes(
    arm: Manipulator,
    result: ModalResult,
    *,
    modes: int = 10,
    compare: ModalResult | None = None,
    fraction: float = SHAPE_SCALE,
    columns: int = 3,
) -> Figure:
    """Mode shapes to scale in the global frame, one panel a mode, axes in metres.

    The undeformed arm is grey; each mode (normalised to a largest displacement of 1) is
    drawn with its largest displacement at ``fraction`` of the arm's extent (the scale is
    in the title). The shoulder's ground, rigid, elastic and pinned joints, the joint bodies
    and the payload are marked. With ``compare`` (another theory of the same arm), each
    mode's MAC partner is drawn dashed over it (the paper's Figure 5).

    Parameters
    ----------
    arm : Manipulator
        The manipulator solved, in the result's posture.
    result : ModalResult
    modes : int
        The first ``modes`` modes.
    compare : ModalResult, optional
    fraction : float
    columns : int
    """
    from validation.compare import pair_modes

    m = min(modes, result.n_modes)
    amp = shape_amplitude(result, fraction)
    partner: dict[int, tuple[int, float]] = {}
    if compare is not None:
        pairing = pair_modes(compare, result)
        for ia, ib, mac in zip(pairing.index_a, pairing.index_b, pairing.mac, strict=True):
            if mac >= WEAK_MAC:  # a weaker match is no partner: its true one lies beyond
                partner[int(ib)] = (int(ia), float(mac))
    lo = result.points.min(axis=0) - 1.3 * amp
    hi = result.points.max(axis=0) + 1.3 * amp
    span = hi - lo
    cols = max(1, min(columns, m))
    rows = math.ceil(m / cols)
    panel_w = 3.6
    panel_h = max(1.6, min(4.0, panel_w * span[1] / max(span[0], 1e-12))) + 0.5
    fig = new_figure(panel_w * cols + 0.3, panel_h * rows + 1.1)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    for ax in axes.flat[m:]:
        ax.set_axis_off()
    for k in range(m):
        ax = axes.flat[k]
        _draw_arm(ax, arm, result, None, amp, colour="0.8")
        ax.plot(0.0, 0.0, marker="^", ms=9, color="k", zorder=4, clip_on=False)
        _draw_arm(ax, arm, result, result.shapes[k], amp, colour=COLOURS[0])
        title = f"mode {k + 1}: {result.frequencies_hz[k]:.5g} Hz"
        if compare is not None and k in partner:
            j, mac = partner[k]
            shape = _aligned(compare.shapes[j], result.shapes[k])
            _draw_arm(ax, arm, compare, shape, amp, colour=COLOURS[3], style="--")
            f_j = compare.frequencies_hz[j]
            title += f"\n{compare.theory} mode {j + 1}: {f_j:.5g} Hz, MAC {mac:.3f}"
        elif compare is not None:
            n = compare.n_modes
            title += f"\nno {compare.theory} partner (MAC >= {WEAK_MAC:g}) in its first {n}"
        ax.set_title(title, fontsize=8)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.grid(True, alpha=0.25)
        ax.tick_params(labelsize=7)
        if k % cols == 0:
            ax.set_ylabel("Y0 (m)", fontsize=8)
        if k >= m - cols:
            ax.set_xlabel("X0 (m)", fontsize=8)
            ax.xaxis.set_tick_params(labelbottom=True)
    fig.legend(
        handles=_legend_handles(arm, compare.theory if compare else None, result.theory),
        loc="outside lower center",
        ncol=4,
        fontsize=7,
        frameon=False,
    )
    fig.suptitle(
        f"{result.case} at ({posture_text(result.angles_deg[1:])}) deg, {result.theory}: "
        f"largest displacement of each mode drawn as {amp:.3g} m "
        f"({100 * fraction:g} % of the arm's extent)",
        fontsize=9,
    )
    return fig
