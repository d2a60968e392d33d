"""The sweep grid of the grid and distributed tests, and its serial sweep (computed once a
session). Tests import this module as ``sweep_grids`` (``tests/`` is on the path:
``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import functools

import numpy as np

import analytic
from flexmodes.cases import load_case
from validation.bundled import case_path
from validation.grid import SweepGrid

THREE_LINK = load_case(case_path("three_link_industrial"))

#: A grid whose arms have more postures (7 x 11 = 77) than one batch of ``analytic.sweep``
#: (64), the folded postures +-180 deg among them, and an elastic elbow of two stiffnesses.
#: With six modes, chunks cut every 12 (or 5) postures instead of every 64 changed the last
#: bits of 168 (264) of its 924 frequencies (up to 1e-13 relative): the bitwise tests can
#: fail.
GRID = SweepGrid(
    THREE_LINK,
    "timoshenko",
    6,
    postures=(tuple(np.linspace(-180.0, 180.0, 7)), tuple(np.linspace(-180.0, 180.0, 11))),
    stiffness=(1e4, 1e6),
    joints=(2,),
)


def serial_sweep(grid: SweepGrid) -> np.ndarray:
    """The serial sweep: ``analytic.sweep`` of the arm of each (stiffness, payload) pair over
    every posture, one call an arm, stacked in grid order; shape (points, modes), Hz."""
    pairs = grid.points // grid.postures_per_arm
    table = grid.posture_table()
    return np.vstack(
        [
            analytic.sweep(grid.arm(p), table, theory=grid.theory, modes=grid.modes)
            for p in range(pairs)
        ]
    )


@functools.cache
def grid_reference() -> np.ndarray:
    """:func:`serial_sweep` of :data:`GRID` (read-only: shared by the tests)."""
    out = serial_sweep(GRID)
    out.setflags(write=False)
    return out
