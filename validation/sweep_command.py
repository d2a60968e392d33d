"""``flexmodes sweep``: exact frequencies over a joint-stiffness range or a posture grid, to CSV
and JSON (and a figure on request).

- ``flexmodes sweep CASE --joint I --stiffness LO:HI:N``: N stiffnesses of joint I (several
  joints with ``--joint 1,2``: the same stiffness at each), log-spaced from LO to HI N m/rad,
  by :func:`analytic.sweep_stiffness`;
- ``flexmodes sweep CASE --angles LO:HI:N[,LO:HI:N...]``: a grid of theta_2 ... theta_n,
  each axis linearly spaced in degrees, by :func:`analytic.sweep`.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from flexmodes.cases import load_case
from flexmodes.errors import CaseError
from flexmodes.model import Manipulator
from validation.command import parse_posture

#: Most points a sweep may have (a stiffness range, or every posture of a grid together).
MAX_POINTS = 100_000


@dataclass(frozen=True)
class Range:
    """``LO:HI:N`` of the command line.

    Attributes
    ----------
    low, high : float
    count : int
    """

    low: float
    high: float
    count: int


def parse_range(text: str, option: str, *, positive: bool, what: str) -> Range:
    """``LO:HI:N`` with LO < HI finite (and > 0 if ``positive``) and N an integer >= 2.

    Raises
    ------
    flexmodes.errors.CaseError
        Naming ``option``, what was found and what is allowed.
    """
    allowed = (
        f"LO:HI:N with {what}, LO < HI{' and LO > 0' if positive else ''}, and N an integer "
        f"in 2..{MAX_POINTS}, e.g. {'1e2:1e11:37' if positive else '0:180:91'}"
    )
    parts = text.split(":")
    if len(parts) != 3:
        raise CaseError("<command line>", option, repr(text), allowed)
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise CaseError("<command line>", option, repr(text), allowed) from None
    ok = math.isfinite(lo) and math.isfinite(hi) and lo < hi and 2 <= n <= MAX_POINTS
    if not ok or (positive and lo <= 0):
        raise CaseError("<command line>", option, repr(text), allowed)
    return Range(lo, hi, n)


def _joints(text: str, arm: Manipulator) -> tuple[int, ...]:
    allowed = f"joint numbers in 1..{arm.n_links}, comma-separated (1 is the shoulder)"
    try:
        joints = tuple(int(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise CaseError("<command line>", "--joint", repr(text), allowed) from None
    if (
        not joints
        or any(not 1 <= j <= arm.n_links for j in joints)
        or len(set(joints)) < len(joints)
    ):
        raise CaseError("<command line>", "--joint", repr(text), allowed)
    return joints


def _write(prefix: Path, columns: list[str], rows: np.ndarray, meta: dict) -> list[Path]:
    prefix.parent.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = prefix.with_suffix(".csv"), prefix.with_suffix(".json")
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        w.writerows([[repr(float(v)) for v in row] for row in rows])
    doc = {**meta, "columns": columns, "rows": rows.tolist()}
    json_path.write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    return [csv_path, json_path]


def _figure_stiffness(arm: Manipulator, k: np.ndarray, f: np.ndarray, joints, path: Path) -> None:
    from validation import plotting

    fig = plotting.new_figure(6.5, 4.0)
    ax = fig.subplots()
    for m in range(f.shape[1]):
        ax.plot(
            k,
            np.where(f[:, m] > 0, f[:, m], np.nan),
            color=plotting.COLOURS[m % 10],
            label=f"mode {m + 1}",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xlabel(f"k_T of joint {', '.join(map(str, joints))} (N m/rad)")
    ax.set_ylabel("frequency (Hz)")
    ax.legend(fontsize=7)
    ax.set_title(f"{arm.name}: exact frequencies (sorted) against joint stiffness", fontsize=9)
    path.write_bytes(plotting.figure_png(fig, dpi=110))


def _figure_postures(arm: Manipulator, axes: list[np.ndarray], f: np.ndarray, path: Path) -> None:
    from validation import plotting

    if len(axes) == 1:
        fig = plotting.new_figure(6.5, 4.0)
        ax = fig.subplots()
        for m in range(f.shape[-1]):
            ax.plot(axes[0], f[:, m], color=plotting.COLOURS[m % 10], label=f"mode {m + 1}")
        ax.set_yscale("log")
        ax.set_xlabel("theta_2 (deg)")
        ax.set_ylabel("frequency (Hz)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    else:
        fig = plotting.new_figure(5.0, 4.2)
        ax = fig.subplots()
        grid = f.reshape(len(axes[0]), -1, f.shape[-1])[..., 0]
        im = ax.pcolormesh(axes[1], axes[0], grid[:, : len(axes[1])], shading="nearest")
        fig.colorbar(im, ax=ax, label="mode 1 (Hz)")
        ax.set_xlabel("theta_3 (deg)")
        ax.set_ylabel("theta_2 (deg)")
    ax.set_title(f"{arm.name}: exact frequencies over the postures", fontsize=9)
    path.write_bytes(plotting.figure_png(fig, dpi=110))


@dataclass(frozen=True)
class SweepOutput:
    """What one sweep computed, ready to write.

    Attributes
    ----------
    columns : list of str
    rows : ndarray, shape (points, columns)
    meta : dict
        The JSON document's other keys.
    prefix : Path
        Where ``.csv`` and ``.json`` go.
    draw : callable
        ``draw(path)`` writes the figure.
    """

    columns: list[str]
    rows: np.ndarray
    meta: dict
    prefix: Path
    draw: Callable[[Path], None]


def stiffness_sweep(
    arm: Manipulator,
    *,
    joint: str,
    stiffness: str,
    posture: str | None,
    theory: str,
    modes: int,
    out: str | None,
    stem: str,
) -> SweepOutput:
    """``--joint I --stiffness LO:HI:N``: :func:`analytic.sweep_stiffness` on a log grid."""
    import analytic

    joints = _joints(joint, arm)
    r = parse_range(stiffness, "--stiffness", positive=True, what="stiffnesses in N m/rad")
    if posture is not None:
        arm = arm.with_angles(parse_posture(posture, arm, "--posture"))
    k = np.logspace(math.log10(r.low), math.log10(r.high), r.count)
    f = analytic.sweep_stiffness(arm, k, joints=joints, theory=theory, modes=modes)
    return SweepOutput(
        columns=["k_T N m/rad", *(f"mode {m + 1} Hz" for m in range(modes))],
        rows=np.column_stack([k, f]),
        meta={
            "schema": "flexmodes.sweep/1",
            "case": arm.name,
            "kind": "stiffness",
            "joints": list(joints),
            "angles_deg": list(arm.angles_deg),
            "theory": theory,
        },
        prefix=Path(out or f"{stem}_joint{'_'.join(map(str, joints))}"),
        draw=lambda path: _figure_stiffness(arm, k, f, joints, path),
    )


def posture_sweep(
    arm: Manipulator, *, angles: str, theory: str, modes: int, out: str | None, stem: str
) -> SweepOutput:
    """``--angles LO:HI:N[,...]``: :func:`analytic.sweep` on a grid of postures."""
    import analytic

    specs = angles.split(",")
    want = arm.n_links - 1
    if want == 0 or len(specs) != want:
        allowed = (
            f"{want} range{'s' if want != 1 else ''} LO:HI:N, comma-separated, one per angle "
            "theta_2 ... theta_n"
            if want
            else "nothing: a one-link arm has no angle"
        )
        raise CaseError("<command line>", "--angles", repr(angles), allowed)
    ranges = [parse_range(s, "--angles", positive=False, what="angles in degrees") for s in specs]
    if math.prod(r.count for r in ranges) > MAX_POINTS:
        raise CaseError(
            "<command line>", "--angles", repr(angles), f"at most {MAX_POINTS} postures in all"
        )
    axes = [np.linspace(r.low, r.high, r.count) for r in ranges]
    grid = np.stack([g.reshape(-1) for g in np.meshgrid(*axes, indexing="ij")], axis=-1)
    f = analytic.sweep(arm, grid, theory=theory, modes=modes)
    return SweepOutput(
        columns=[
            *(f"theta_{i + 2} deg" for i in range(want)),
            *(f"mode {m + 1} Hz" for m in range(modes)),
        ],
        rows=np.column_stack([grid, f]),
        meta={
            "schema": "flexmodes.sweep/1",
            "case": arm.name,
            "kind": "postures",
            "theory": theory,
        },
        prefix=Path(out or f"{stem}_postures"),
        draw=lambda path: _figure_postures(arm, axes, f, path),
    )


def sweep_command(
    *,
    case: str,
    joint: str | None = None,
    stiffness: str | None = None,
    angles: str | None = None,
    posture: str | None = None,
    theory: str = "timoshenko",
    modes: int = 6,
    out: str | None = None,
    figure: str | None = None,
    stream: TextIO | None = None,
) -> int:
    """Run one sweep and write its CSV and JSON (see the module docstring); exit status 0.

    Raises
    ------
    flexmodes.errors.CaseError
        For a bad case file, range, joint, posture or option combination.
    """
    stream = stream or sys.stderr
    arm = load_case(case)
    if isinstance(modes, bool) or modes < 1:
        raise CaseError("<command line>", "--modes", repr(modes), "an integer >= 1")
    stiffness_mode = joint is not None or stiffness is not None
    if stiffness_mode == (angles is not None):
        raise CaseError(
            "<command line>",
            "options",
            "both or neither of a stiffness sweep and a posture sweep",
            "either --joint I --stiffness LO:HI:N, or --angles LO:HI:N[,LO:HI:N...]",
        )
    stem = Path(case).stem
    if stiffness_mode:
        if joint is None or stiffness is None:
            missing = "--joint" if joint is None else "--stiffness"
            raise CaseError("<command line>", missing, "nothing", "it too, for a stiffness sweep")
        result = stiffness_sweep(
            arm,
            joint=joint,
            stiffness=stiffness,
            posture=posture,
            theory=theory,
            modes=modes,
            out=out,
            stem=stem,
        )
    else:
        if posture is not None:
            raise CaseError("<command line>", "--posture", repr(posture), "nothing with --angles")
        result = posture_sweep(arm, angles=angles, theory=theory, modes=modes, out=out, stem=stem)
    written = _write(result.prefix, result.columns, result.rows, result.meta)
    if figure:
        result.draw(Path(figure))
        written.append(Path(figure))
    print(
        f"flexmodes: {len(result.rows)} points written to {', '.join(map(str, written))}",
        file=stream,
    )
    return 0
