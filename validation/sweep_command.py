"""``flexmodes sweep``: exact frequencies over a joint-stiffness range or a posture grid, to CSV
and JSON (and a figure on request).

- ``flexmodes sweep CASE --joint I --stiffness LO:HI:N``: N stiffnesses of joint I (several
  joints with ``--joint 1,2``: the same stiffness at each), log-spaced from LO to HI N m/rad,
  by :func:`analytic.sweep_stiffness`;
- ``flexmodes sweep CASE --angles LO:HI:N[,LO:HI:N...]``: a grid of theta_2 ... theta_n,
  each axis linearly spaced in degrees, by :func:`analytic.sweep`;
- a grid, the product of a posture grid, a stiffness range and a payload range
  (``--payload LO:HI:N``, the mass at the tip of the last link), or any sweep run on a
  dask.distributed cluster (``--workers N``, ``--scheduler ADDRESS``): cut into chunks and
  gathered in grid order by :mod:`validation.distributed` (:func:`grid_sweep`), written as
  CSV, JSON and an ``.npz`` array with the grid's coordinates.
"""

from __future__ import annotations

import csv
import json
import math
import re
import sys
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from flexmodes.cases import load_case
from flexmodes.errors import CaseError, SolverError
from flexmodes.model import Manipulator, Theory
from flexmodes.text import plural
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


def _json_rows(rows: np.ndarray) -> list:
    """The rows as lists; NaN (the points of a failed chunk) as null."""
    listed = rows.tolist()
    if np.isnan(rows).any():
        listed = [[None if v != v else v for v in row] for row in listed]
    return listed


def _write(
    prefix: Path, columns: list[str], rows: np.ndarray, meta: dict, *, json_rows: bool = True
) -> list[Path]:
    prefix.parent.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = prefix.with_suffix(".csv"), prefix.with_suffix(".json")
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        # a generator: a grid of millions of rows is never held as text in memory
        w.writerows([repr(v) for v in row.tolist()] for row in rows)
    doc = {**meta, "columns": columns}
    if json_rows:
        doc["rows"] = _json_rows(rows)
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
    draw : callable or None
        ``draw(path)`` writes the figure; None: this sweep has none.
    json_rows : bool
        Whether the JSON carries the rows too (not for a grid of more than
        :data:`MAX_POINTS` points: they are in the CSV and the array).
    extra : callable or None
        ``extra(prefix)`` writes further files and returns their paths.
    problem : str or None
        Why the sweep is incomplete (written, then reported with exit status 1).
    notes : list of str
        Warnings to show, one line each (chunks that were retried).
    """

    columns: list[str]
    rows: np.ndarray
    meta: dict
    prefix: Path
    draw: Callable[[Path], None] | None
    json_rows: bool = True
    extra: Callable[[Path], list[Path]] | None = None
    problem: str | None = None
    notes: list[str] = field(default_factory=list)


def stiffness_sweep(
    arm: Manipulator,
    *,
    joint: str,
    stiffness: str,
    posture: str | None,
    theory: Theory,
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


def _posture_axes(angles: str, arm: Manipulator) -> list[np.ndarray]:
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
    return [np.linspace(r.low, r.high, r.count) for r in ranges]


def posture_sweep(
    arm: Manipulator, *, angles: str, theory: Theory, modes: int, out: str | None, stem: str
) -> SweepOutput:
    """``--angles LO:HI:N[,...]``: :func:`analytic.sweep` on a grid of postures."""
    import analytic

    axes = _posture_axes(angles, arm)
    want = arm.n_links - 1
    if math.prod(len(a) for a in axes) > MAX_POINTS:
        raise CaseError(
            "<command line>", "--angles", repr(angles), f"at most {MAX_POINTS} postures in all"
        )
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


#: Most points of a grid run on a cluster (:data:`validation.grid.MAX_GRID_POINTS`); one run
#: in this process keeps to :data:`MAX_POINTS`.
MAX_DISTRIBUTED_POINTS = 10_000_000

#: A scheduler address: SCHEME://HOST:PORT with one of dask's network protocols.
_ADDRESS = re.compile(r"(tcp|tls|ws|wss|ucx)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):[0-9]{1,5}")


@dataclass(frozen=True)
class Execution:
    """Where ``flexmodes sweep`` runs a grid.

    Attributes
    ----------
    scheduler : str or None
        Address of a running dask scheduler.
    workers : int or None
        Worker processes of a LocalCluster on this machine.
    chunk_size : int or None
        Points a chunk (None: chosen from the grid and the workers).
    retries : int or None
        Attempts after the first of a failed chunk (None: the default).
    progress : bool
        A progress bar on standard error.
    """

    scheduler: str | None = None
    workers: int | None = None
    chunk_size: int | None = None
    retries: int | None = None
    progress: bool = True

    @property
    def distributed(self) -> bool:
        """True when a dask cluster runs the grid."""
        return self.scheduler is not None or self.workers is not None


def check_execution(execution: Execution) -> None:
    """Refuse options of the execution that cannot be honoured, one line each.

    Raises
    ------
    flexmodes.errors.CaseError
    """
    e = execution
    if e.scheduler is not None and e.workers is not None:
        raise CaseError(
            "<command line>",
            "--workers",
            f"--workers {e.workers} with --scheduler",
            "one of them: --workers N starts a cluster on this machine, a scheduler's "
            "workers are its own",
        )
    if e.scheduler is not None and not _ADDRESS.fullmatch(e.scheduler):
        raise CaseError(
            "<command line>",
            "--scheduler",
            repr(e.scheduler),
            "a dask scheduler address SCHEME://HOST:PORT with SCHEME tcp, tls, ws, wss or "
            "ucx, e.g. tcp://10.0.0.5:8786",
        )
    for option, value, low in (
        ("--workers", e.workers, 1),
        ("--chunk-size", e.chunk_size, 1),
        ("--retries", e.retries, 0),
    ):
        if value is not None and (isinstance(value, bool) or value < low):
            raise CaseError("<command line>", option, repr(value), f"an integer >= {low}")
    if e.retries is not None and not e.distributed:
        raise CaseError(
            "<command line>",
            "--retries",
            repr(e.retries),
            "--retries only with --workers N or --scheduler ADDRESS (a sweep run in this "
            "process is not retried: the same error would repeat)",
        )


def _payload_range(text: str) -> Range:
    allowed = (
        f"LO:HI:N with masses in kg, 0 <= LO < HI, and N an integer in 2..{MAX_POINTS}, e.g. 0:20:5"
    )
    try:
        r = parse_range(text, "--payload", positive=False, what="masses in kg")
    except CaseError:
        raise CaseError("<command line>", "--payload", repr(text), allowed) from None
    if r.low < 0:
        raise CaseError("<command line>", "--payload", repr(text), allowed)
    return r


def _failure_rows(records) -> list[dict]:
    return [
        {
            "chunk": f.chunk.index,
            "points": [f.chunk.start, f.chunk.stop - 1],
            "attempts": f.attempts,
            "error": f.error,
        }
        for f in records
    ]


def _run(grid, execution: Execution, stream: TextIO):
    """Run ``grid`` as ``execution`` says; returns the GridResult and the place it ran."""
    from validation.distributed import (
        DEFAULT_RETRIES,
        DistributedUnavailable,
        open_client,
        run_grid,
        run_serial,
        worker_threads,
    )
    from validation.runner import Progress

    bar = Progress(enabled=execution.progress, stream=stream)
    if not execution.distributed:
        with bar.stage("sweep", grid.points, unit="point"):
            result = run_serial(grid, chunk_size=execution.chunk_size, progress=bar.step)
        return result, "this process"
    # distributed: a scheduler or a number of workers
    where = execution.scheduler or f"a local cluster of {plural(execution.workers or 0, 'worker')}"
    option = "--scheduler" if execution.scheduler else "--workers"
    with ExitStack() as stack:
        try:
            client = stack.enter_context(
                open_client(scheduler=execution.scheduler, workers=execution.workers)
            )
        except DistributedUnavailable:
            raise CaseError(
                "<command line>",
                option,
                "dask.distributed not installed",
                "--workers and --scheduler with the optional extra: "
                "pip install 'flexmodes[distributed]'",
            ) from None
        except OSError as exc:
            what = "reach the dask scheduler at" if execution.scheduler else "start"
            raise SolverError("analytic", f"cannot {what} {where}: {exc}") from None
        print(
            f"flexmodes: {grid.points} points on {where} "
            f"({plural(worker_threads(client), 'worker thread')})",
            file=stream,
        )
        with bar.stage("sweep", grid.points, unit="point"):
            result = run_grid(
                grid,
                client=client,
                chunk_size=execution.chunk_size,
                retries=DEFAULT_RETRIES if execution.retries is None else execution.retries,
                progress=bar.step,
            )
    return result, where


@dataclass(frozen=True)
class GridAxes:
    """The axes of a grid sweep, parsed and checked (:func:`grid_axes`).

    Attributes
    ----------
    arm : Manipulator
        The case, in the ``--posture`` given (when there is no posture axis).
    postures : list of ndarray
        theta_2 ... theta_n values of a posture axis (empty: none), degrees.
    stiffness : ndarray or None
        Joint stiffnesses, N m/rad.
    joints : tuple of int or None
        The joints given that stiffness.
    payload : ndarray or None
        Tip masses of the last link, kg.
    kind : str
        ``"postures"``, ``"stiffness"`` or ``"payload"`` for one axis kind, else ``"grid"``.
    """

    arm: Manipulator
    postures: list[np.ndarray]
    stiffness: np.ndarray | None
    joints: tuple[int, ...] | None
    payload: np.ndarray | None
    kind: str


def _stiffness_joints(arm: Manipulator, joint: str | None, stiffness: str | None):
    """The joints of a stiffness axis, None without one; both options or neither."""
    if joint is None and stiffness is None:
        return None
    if joint is None or stiffness is None:
        missing = "--joint" if joint is None else "--stiffness"
        raise CaseError("<command line>", missing, "nothing", "it too, for a stiffness axis")
    return _joints(joint, arm)


def _check_points(axes: GridAxes, angles: str | None, execution: Execution) -> None:
    """Refuse a grid of more points than the execution may run, naming its first axis."""
    limit = MAX_DISTRIBUTED_POINTS if execution.distributed else MAX_POINTS
    lengths = [len(a) for a in (*axes.postures, axes.stiffness, axes.payload) if a is not None]
    points = math.prod(lengths)
    if points <= limit:
        return
    where = "on a cluster" if execution.distributed else "in this process"
    hint = "" if execution.distributed else " (more with --workers N or --scheduler)"
    if angles is not None:
        option = "--angles"
    else:
        option = "--stiffness" if axes.stiffness is not None else "--payload"
    raise CaseError(
        "<command line>",
        option,
        f"a grid of {points} points",
        f"at most {limit} points {where}{hint}",
    )


def grid_axes(
    arm: Manipulator,
    *,
    angles: str | None,
    joint: str | None,
    stiffness: str | None,
    payload: str | None,
    posture: str | None,
    figure: bool,
    execution: Execution,
) -> GridAxes:
    """The axes of :func:`grid_sweep` from its options, checked against each other.

    Raises
    ------
    flexmodes.errors.CaseError
        A stiffness axis without its joint (or the reverse), ``--posture`` with ``--angles``,
        a bad range, more points than ``execution`` may run, or ``--figure`` for a grid or a
        payload sweep.
    """
    joints = _stiffness_joints(arm, joint, stiffness)
    if angles is not None and posture is not None:
        raise CaseError("<command line>", "--posture", repr(posture), "nothing with --angles")
    if posture is not None:
        arm = arm.with_angles(parse_posture(posture, arm, "--posture"))
    postures = _posture_axes(angles, arm) if angles is not None else []
    k = None
    if stiffness is not None:
        r = parse_range(stiffness, "--stiffness", positive=True, what="stiffnesses in N m/rad")
        k = np.logspace(math.log10(r.low), math.log10(r.high), r.count)
    m = None
    if payload is not None:
        r = _payload_range(payload)
        m = np.linspace(r.low, r.high, r.count)
    swept = [name for name, on in (("postures", postures), ("stiffness", k is not None)) if on]
    if m is not None:
        swept.append("payload")
    kind = swept[0] if len(swept) == 1 else "grid"
    axes = GridAxes(arm=arm, postures=postures, stiffness=k, joints=joints, payload=m, kind=kind)
    _check_points(axes, angles, execution)
    if figure and kind in ("payload", "grid"):
        raise CaseError(
            "<command line>",
            "--figure",
            f"--figure with a {'grid' if kind == 'grid' else 'payload sweep'}",
            "--figure for a stiffness sweep or a posture map alone",
        )
    return axes


def _grid_meta(axes: GridAxes, grid, result, where: str, theory: Theory) -> dict:
    """The JSON document of a grid sweep but its columns and rows."""
    meta = {
        "schema": "flexmodes.sweep/1",
        "case": axes.arm.name,
        "kind": axes.kind,
        "theory": theory,
        "dims": [a.name for a in grid.axes],
        "shape": list(grid.shape),
        "coords": {a.name: list(a.values) for a in grid.axes},
        "complete": result.complete,
        "failed_chunks": _failure_rows(result.failures),
        "retried_chunks": _failure_rows(result.retried),
        "execution": {
            "where": where,
            "worker_threads": result.workers,
            "chunk_size": result.chunk_size,
            "chunks": result.chunks,
            "elapsed_s": result.elapsed_s,
        },
    }
    if axes.joints is not None:
        meta["joints"] = list(axes.joints)
    if not axes.postures:
        meta["angles_deg"] = list(axes.arm.angles_deg)
    return meta


def _grid_prefix(axes: GridAxes, out: str | None, stem: str) -> Path:
    """Where the files of a grid sweep go: ``--out``, else named after the case and kind."""
    default = {
        "postures": f"{stem}_postures",
        "stiffness": f"{stem}_joint{'_'.join(map(str, axes.joints or ()))}",
    }.get(axes.kind, f"{stem}_grid")
    return Path(out or default)


def _npz_writer(grid, result) -> Callable[[Path], list[Path]]:
    """``extra(prefix)`` of a grid sweep: ``PREFIX.npz`` with the frequencies and the axes."""

    def extra(prefix: Path) -> list[Path]:
        path = prefix.with_suffix(".npz")
        # as Any: numpy's stubs would match an axis name against the keyword allow_pickle
        coords: dict[str, Any] = {a.name: np.asarray(a.values) for a in grid.axes}
        np.savez(
            path,
            frequencies_hz=result.values(),
            complete=np.array(result.complete),
            **coords,
        )
        return [path]

    return extra


def _grid_figure(axes: GridAxes, f: np.ndarray) -> Callable[[Path], None] | None:
    """``draw(path)`` of a stiffness sweep or a posture map run as a grid; None for others."""
    if axes.kind == "postures":
        return lambda path: _figure_postures(axes.arm, axes.postures, f, path)
    if axes.kind == "stiffness":
        k = axes.stiffness
        assert k is not None  # a stiffness sweep has its stiffness axis
        return lambda path: _figure_stiffness(axes.arm, k, f, axes.joints, path)
    return None


def _grid_problem(result, grid) -> str | None:
    """Why a grid sweep is incomplete (chunks that failed every attempt), or None."""
    if result.complete:
        return None
    first = result.failures[0]
    return (
        f"sweep incomplete: {plural(len(result.failures), 'chunk')} of {result.chunks} "
        f"({result.missing_points} of {grid.points} points) failed every attempt; "
        f"first: {first.describe()}; their points are NaN in the files written, marked "
        '"complete": false'
    )


def grid_sweep(
    arm: Manipulator,
    *,
    angles: str | None,
    joint: str | None,
    stiffness: str | None,
    payload: str | None,
    posture: str | None,
    theory: Theory,
    modes: int,
    out: str | None,
    stem: str,
    figure: bool,
    execution: Execution,
    stream: TextIO,
) -> SweepOutput:
    """A grid of postures x joint stiffness x payload, chunk by chunk (see the module
    docstring); on a dask cluster when ``execution`` says so.

    The CSV has a row a point (coordinates, then frequencies), the JSON the grid's axes, how
    it ran, and the chunks retried or failed; ``PREFIX.npz`` holds ``frequencies_hz`` of shape
    (*shape, modes) and each axis's values under its name (``k_T``, ``payload``,
    ``theta_2`` ...). A chunk that failed every attempt leaves NaN at its points (null in
    the JSON), ``"complete": false``, and :attr:`SweepOutput.problem` set.
    """
    from validation.grid import SweepGrid

    check_execution(execution)
    axes = grid_axes(
        arm,
        angles=angles,
        joint=joint,
        stiffness=stiffness,
        payload=payload,
        posture=posture,
        figure=figure,
        execution=execution,
    )
    grid = SweepGrid(
        axes.arm,
        theory,
        modes,
        postures=tuple(tuple(a) for a in axes.postures),
        stiffness=None if axes.stiffness is None else tuple(axes.stiffness),
        joints=axes.joints or (1,),
        payload=None if axes.payload is None else tuple(axes.payload),
    )
    result, where = _run(grid, execution, stream)
    f = result.frequencies_hz
    notes = [
        f"{r.describe()}; {'given up' if r in result.failures else 'submitted again'}"
        for r in result.retried
    ]
    return SweepOutput(
        columns=[a.column for a in grid.axes] + [f"mode {i + 1} Hz" for i in range(modes)],
        rows=np.column_stack([grid.coordinates(), f]),
        meta=_grid_meta(axes, grid, result, where, theory),
        prefix=_grid_prefix(axes, out, stem),
        draw=_grid_figure(axes, f),
        json_rows=grid.points <= MAX_POINTS,
        extra=_npz_writer(grid, result),
        problem=_grid_problem(result, grid),
        notes=notes,
    )


def sweep_command(
    *,
    case: str,
    joint: str | None = None,
    stiffness: str | None = None,
    angles: str | None = None,
    posture: str | None = None,
    payload: str | None = None,
    theory: Theory = "timoshenko",
    modes: int = 6,
    out: str | None = None,
    figure: str | None = None,
    execution: Execution | None = None,
    stream: TextIO | None = None,
) -> int:
    """Run one sweep and write its CSV and JSON (see the module docstring); exit status 0.

    A stiffness sweep or a posture map alone runs as before in this process; a grid of
    several kinds of axis, a payload axis, or a distributed ``execution`` goes through
    :func:`grid_sweep`, which writes an ``.npz`` array too.

    Raises
    ------
    flexmodes.errors.CaseError
        For a bad case file, range, joint, posture or option combination.
    flexmodes.errors.SolverError
        When the scheduler cannot be reached, or when chunks of a grid failed every attempt
        (after the partial result is written, marked ``"complete": false``).
    """
    stream = stream or sys.stderr
    execution = execution or Execution()
    arm = load_case(case)
    if isinstance(modes, bool) or modes < 1:
        raise CaseError("<command line>", "--modes", repr(modes), "an integer >= 1")
    result = _sweep(
        arm,
        joint=joint,
        stiffness=stiffness,
        angles=angles,
        posture=posture,
        payload=payload,
        theory=theory,
        modes=modes,
        out=out,
        stem=Path(case).stem,
        figure=bool(figure),
        execution=execution,
        stream=stream,
    )
    for note in result.notes:
        print(f"flexmodes: warning: {note}", file=stream)
    written = write_output(result, figure=Path(figure) if figure else None)
    if result.problem is not None:
        raise SolverError("analytic", f"{result.problem}: {', '.join(map(str, written))}")
    print(
        f"flexmodes: {len(result.rows)} points written to {', '.join(map(str, written))}",
        file=stream,
    )
    return 0


def _sweep(
    arm: Manipulator,
    *,
    joint: str | None,
    stiffness: str | None,
    angles: str | None,
    posture: str | None,
    payload: str | None,
    theory: Theory,
    modes: int,
    out: str | None,
    stem: str,
    figure: bool,
    execution: Execution,
    stream: TextIO,
) -> SweepOutput:
    """The sweep the options ask for: a grid (:func:`grid_sweep`) for several kinds of axis,
    a payload axis or a distributed execution, else a stiffness sweep or a posture map."""
    stiffness_mode = joint is not None or stiffness is not None
    if not (stiffness_mode or angles is not None or payload is not None):
        raise CaseError(
            "<command line>",
            "options",
            "no axis to sweep",
            "--joint I --stiffness LO:HI:N, --angles LO:HI:N[,LO:HI:N...], --payload LO:HI:N, "
            "or several of them (a grid)",
        )
    axes_kinds = sum((stiffness_mode, angles is not None, payload is not None))
    if axes_kinds > 1 or payload is not None or execution.distributed:
        return grid_sweep(
            arm,
            angles=angles,
            joint=joint,
            stiffness=stiffness,
            payload=payload,
            posture=posture,
            theory=theory,
            modes=modes,
            out=out,
            stem=stem,
            figure=figure,
            execution=execution,
            stream=stream,
        )
    check_execution(execution)
    if stiffness_mode:
        if joint is None or stiffness is None:
            missing = "--joint" if joint is None else "--stiffness"
            raise CaseError("<command line>", missing, "nothing", "it too, for a stiffness sweep")
        return stiffness_sweep(
            arm,
            joint=joint,
            stiffness=stiffness,
            posture=posture,
            theory=theory,
            modes=modes,
            out=out,
            stem=stem,
        )
    if posture is not None:
        raise CaseError("<command line>", "--posture", repr(posture), "nothing with --angles")
    assert angles is not None  # the one axis left
    return posture_sweep(arm, angles=angles, theory=theory, modes=modes, out=out, stem=stem)


def write_output(result: SweepOutput, *, figure: Path | None) -> list[Path]:
    """Write a sweep's CSV and JSON, its further files and, if asked and it has one, its
    figure; the paths written."""
    written = _write(
        result.prefix, result.columns, result.rows, result.meta, json_rows=result.json_rows
    )
    if result.extra is not None:
        written += result.extra(result.prefix)
    if figure is not None and result.draw is not None:
        result.draw(figure)
        written.append(figure)
    return written
