"""Sweep grids: postures x joint stiffness x payload, cut into chunks of points (pure).

A :class:`SweepGrid` is the product of up to three kinds of axis, in this order: the
torsional stiffness k_T given to one or several joints together, the payload (the mass of
the body at the tip of the last link), and theta_2 ... theta_n. Its points are numbered in
C order (the last posture angle varies fastest), and a :class:`Chunk` is a contiguous range
of those numbers, so that a chunk is described by two integers and the grid is sent to a
worker once (:mod:`validation.distributed`).

A chunk is a whole number of the batches in which :func:`analytic.sweep` searches the
postures of one arm, so that :func:`evaluate_chunk`, one ``analytic.sweep`` call for each
(stiffness, payload) pair the chunk touches, searches exactly the batches of the serial
sweep (``analytic.sweep`` of the arm at each pair over every posture) and equals it bitwise.
Chunks cut anywhere else may differ from it in the last bits (1e-13 relative was seen):
a batch's refinement runs until all of its roots have converged.

Nothing here reads or writes files, prints, or imports dask.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flexmodes.model import Manipulator, Theory, check_modes, check_theory

#: Most points of a grid: its gathered frequencies (points x modes x 8 bytes, 480 MB for six
#: modes) and the coordinates of its CSV rows stay well inside one machine's memory.
MAX_GRID_POINTS = 10_000_000

#: Chunks aimed at for each worker thread when the chunk size is chosen for a run: enough
#: that a slow or lost worker leaves little idle time at the end.
CHUNKS_PER_WORKER = 4

#: Largest default chunk (points). At 300-600 postures/s a chunk of 1024 postures is 2-3 s of
#: work, against about 1-10 ms of scheduler cost a task (benchmarks/dask_sweeps.py).
MAX_DEFAULT_CHUNK = 1024


@dataclass(frozen=True)
class Axis:
    """One axis of a grid.

    Attributes
    ----------
    name : str
        ``"k_T"``, ``"payload"`` or ``"theta_2"`` ... ``"theta_n"``.
    column : str
        Its CSV column header, with the unit.
    values : tuple of float
        N m/rad, kg or degrees.
    """

    name: str
    column: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class Chunk:
    """Points ``start`` .. ``stop - 1`` of a grid, in C order.

    Attributes
    ----------
    index : int
        0-based number of the chunk.
    start, stop : int
    """

    index: int
    start: int
    stop: int

    @property
    def size(self) -> int:
        """Number of points."""
        return self.stop - self.start

    def describe(self) -> str:
        """``chunk 3 (points 192..255)``."""
        return f"chunk {self.index} (points {self.start}..{self.stop - 1})"


def _values(name: str, values, *, low: float) -> tuple[float, ...]:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(a < low):
        bound = f" >= {low:g}" if math.isfinite(low) else ""
        raise ValueError(
            f"{name} must be a non-empty 1-D sequence of finite values{bound}; "
            f"got {np.asarray(values)!r}"
        )
    return tuple(float(v) for v in a)


@dataclass(frozen=True)
class SweepGrid:
    """Frequencies wanted on the product of posture, joint-stiffness and payload axes.

    Parameters
    ----------
    manipulator : Manipulator
        The arm; what no axis sweeps keeps the arm's own value (with no posture axes, every
        point is in the arm's own posture).
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        Natural frequencies a point, >= 1.
    postures : tuple of tuple of float
        Either empty or one axis for each of theta_2 ... theta_n, degrees.
    stiffness : tuple of float, optional
        k_T, N m/rad, each >= 0 (0 is a pin), given to every joint of ``joints`` together.
    joints : tuple of int
        1-based joints of the stiffness axis (1 is the shoulder).
    payload : tuple of float, optional
        Mass of the body at the tip of the last link, kg, each >= 0 (its rotary inertia is
        the arm's own).

    Raises
    ------
    ValueError
        For an axis that is empty or not finite, a negative stiffness or mass, a joint outside
        1..n, posture axes that are not one per angle, no axis at all, or more than
        :data:`MAX_GRID_POINTS` points.
    """

    manipulator: Manipulator
    theory: Theory
    modes: int
    postures: tuple[tuple[float, ...], ...] = ()
    stiffness: tuple[float, ...] | None = None
    joints: tuple[int, ...] = (1,)
    payload: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        check_theory(self.theory)
        check_modes(self.modes)
        want = self.manipulator.n_links - 1
        if self.postures and len(self.postures) != want:
            raise ValueError(
                f"postures must have one axis for each of theta_2 ... theta_n ({want}); got "
                f"{len(self.postures)}"
            )
        object.__setattr__(
            self,
            "postures",
            tuple(_values(f"postures[{i}]", a, low=-math.inf) for i, a in enumerate(self.postures)),
        )
        if self.stiffness is not None:
            object.__setattr__(self, "stiffness", _values("stiffness", self.stiffness, low=0.0))
        if self.payload is not None:
            object.__setattr__(self, "payload", _values("payload", self.payload, low=0.0))
        joints = tuple(self.joints)
        n = self.manipulator.n_links
        if (
            not joints
            or any(not (isinstance(j, int | np.integer) and 1 <= j <= n) for j in joints)
            or len(set(joints)) < len(joints)
        ):
            raise ValueError(f"joints must be distinct joint numbers in 1..{n}; got {joints!r}")
        object.__setattr__(self, "joints", tuple(int(j) for j in joints))
        if not self.axes:
            raise ValueError("a grid needs at least one axis: postures, stiffness or payload")
        if self.points > MAX_GRID_POINTS:
            raise ValueError(f"a grid has at most {MAX_GRID_POINTS} points; got {self.points}")

    @property
    def axes(self) -> tuple[Axis, ...]:
        """The swept axes in grid order: k_T, payload, theta_2 ... theta_n (those given)."""
        out = []
        if self.stiffness is not None:
            out.append(Axis("k_T", "k_T N m/rad", self.stiffness))
        if self.payload is not None:
            out.append(Axis("payload", "payload kg", self.payload))
        for i, values in enumerate(self.postures):
            out.append(Axis(f"theta_{i + 2}", f"theta_{i + 2} deg", values))
        return tuple(out)

    @property
    def shape(self) -> tuple[int, ...]:
        """Length of each axis of :attr:`axes`."""
        return tuple(len(a.values) for a in self.axes)

    @property
    def points(self) -> int:
        """Number of points (the product of :attr:`shape`)."""
        return math.prod(self.shape)

    @property
    def postures_per_arm(self) -> int:
        """Points of one (stiffness, payload) pair: the size of the posture grid (1 without
        posture axes)."""
        return math.prod(len(a) for a in self.postures)

    def coordinates(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """The coordinates of points ``start`` .. ``stop - 1``.

        Returns
        -------
        ndarray, shape (stop - start, len(axes))
            In the units of each axis.
        """
        stop = self.points if stop is None else stop
        index = np.unravel_index(np.arange(start, stop), self.shape)
        return np.column_stack(
            [np.asarray(a.values)[i] for a, i in zip(self.axes, index, strict=True)]
        )

    def posture_table(self) -> np.ndarray:
        """theta_2 ... theta_n of every posture of the posture grid, C order, degrees.

        Returns
        -------
        ndarray, shape (postures_per_arm, n - 1)
            The arm's own posture alone when there are no posture axes.
        """
        if not self.postures:
            return np.asarray([self.manipulator.angles_deg[1:]], dtype=float).reshape(1, -1)
        mesh = np.meshgrid(*(np.asarray(a) for a in self.postures), indexing="ij")
        return np.column_stack([m.reshape(-1) for m in mesh])

    def arm(self, pair: int) -> Manipulator:
        """The arm of (stiffness, payload) pair number ``pair`` (C order over the two axes)."""
        n_payload = 1 if self.payload is None else len(self.payload)
        k_index, m_index = divmod(pair, n_payload)
        arm = self.manipulator
        if self.stiffness is not None:
            for j in self.joints:
                arm = arm.with_joint_stiffness(j, self.stiffness[k_index])
        if self.payload is not None:
            last = replace(arm.links[-1], tip_mass=self.payload[m_index])
            arm = replace(arm, links=(*arm.links[:-1], last))
        return arm


def posture_batch() -> int | None:
    """Postures that :func:`analytic.sweep` searches together, or None if it does not say.

    ``analytic.sweep`` searches its postures in batches of this many, from the first, and the
    last bits of a posture's frequencies can depend on the other postures of its batch (the
    refinement of a batch runs until all its roots have converged). A chunk that starts a
    call on a batch boundary therefore repeats the serial sweep's batches exactly.
    """
    try:
        from analytic.dynamic_stiffness import SWEEP_BATCH
    except ImportError:  # the exact solver's layout changed: fall back to whole arms
        return None
    return int(SWEEP_BATCH)


def chunks(grid: SweepGrid, size: int, *, batch: int | None = None) -> tuple[Chunk, ...]:
    """The points of ``grid`` cut into chunks of about ``size`` points.

    A chunk is a whole number of *blocks*: ``batch`` consecutive postures of one (stiffness,
    payload) pair, starting from that pair's first posture (the last block of a pair is
    shorter); with ``batch`` None a block is all the postures of a pair. Each chunk has as
    many blocks as fit in ``size`` points, and at least one. With ``batch`` the batch of
    :func:`analytic.sweep` (:func:`posture_batch`), every call of :func:`evaluate_chunk`
    searches the same batches as the serial sweep, so a chunked run equals it bitwise.

    Parameters
    ----------
    grid : SweepGrid
    size : int
        Points a chunk wanted, >= 1.
    batch : int, optional
        Postures of a block, >= 1.

    Raises
    ------
    ValueError
        For ``size`` or ``batch`` < 1.
    """
    for name, value in (("size", size), ("batch", 1 if batch is None else batch)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1; got {value!r}")
    per_arm = grid.postures_per_arm
    block = per_arm if batch is None else min(int(batch), per_arm)
    pairs = grid.points // per_arm
    within = np.arange(0, per_arm, block)
    starts = (np.arange(pairs)[:, None] * per_arm + within[None, :]).reshape(-1)
    first = starts[:: max(1, int(size) // block)]
    stops = np.append(first[1:], grid.points)
    return tuple(
        Chunk(i, int(a), int(b)) for i, (a, b) in enumerate(zip(first, stops, strict=True))
    )


def default_chunk_size(points: int, workers: int) -> int:
    """Points a chunk for ``workers`` worker threads: about :data:`CHUNKS_PER_WORKER` chunks
    each, at most :data:`MAX_DEFAULT_CHUNK` points."""
    target = math.ceil(points / (CHUNKS_PER_WORKER * max(1, workers)))
    return max(1, min(MAX_DEFAULT_CHUNK, target))


def evaluate_chunk(grid: SweepGrid, chunk: Chunk) -> np.ndarray:
    """The frequencies of the points of ``chunk``.

    Parameters
    ----------
    grid : SweepGrid
    chunk : Chunk
        Within ``0 .. grid.points``.

    Returns
    -------
    ndarray, shape (chunk.size, grid.modes)
        Hz, ascending in each row (a pinned joint's rigid-body mode is 0.0).

    Raises
    ------
    flexmodes.errors.SolverError
        When a root of some point cannot be resolved.
    """
    import analytic

    if not 0 <= chunk.start < chunk.stop <= grid.points:
        raise ValueError(f"{chunk.describe()} is outside the grid's {grid.points} points")
    table = grid.posture_table()
    per_arm = table.shape[0]
    out = np.empty((chunk.size, grid.modes))
    # one analytic.sweep for each (stiffness, payload) pair the chunk touches: a loop over
    # arms, the postures of each arm in one call
    first, last = chunk.start // per_arm, (chunk.stop - 1) // per_arm
    for pair in range(first, last + 1):
        lo = max(chunk.start, pair * per_arm)
        hi = min(chunk.stop, (pair + 1) * per_arm)
        out[lo - chunk.start : hi - chunk.start] = analytic.sweep(
            grid.arm(pair),
            table[lo - pair * per_arm : hi - pair * per_arm],
            theory=grid.theory,
            modes=grid.modes,
        )
    return out
