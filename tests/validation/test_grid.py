"""Sweep grids (validation.grid) and their serial run: coordinates in C order, the arm of
each (stiffness, payload) pair, chunks that cover the grid once on batch boundaries, and a
chunked serial run equal bitwise to ``analytic.sweep`` of each arm. No dask here
(tests/validation/test_distributed.py runs the grids on a cluster)."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_grids import GRID, THREE_LINK, grid_reference

import analytic
from flexmodes.cases import load_case
from validation.bundled import case_path
from validation.distributed import run_serial
from validation.grid import (
    MAX_GRID_POINTS,
    Chunk,
    SweepGrid,
    chunks,
    default_chunk_size,
    evaluate_chunk,
    posture_batch,
)

TWO_LINK = load_case(case_path("two_link_paper"))


#: Every kind of axis: 3 stiffnesses of joints 2 and 3 together, 2 payloads, 4 x 5 postures.
FULL = SweepGrid(
    THREE_LINK,
    "euler-bernoulli",
    2,
    postures=((0.0, 30.0, 60.0, 90.0), (-90.0, -45.0, 0.0, 45.0, 90.0)),
    stiffness=(1e3, 1e5, 1e7),
    joints=(2, 3),
    payload=(0.0, 5.0),
)


def test_coordinates_are_the_product_of_the_axes_in_c_order():
    coords = FULL.coordinates()
    assert FULL.shape == (3, 2, 4, 5) and coords.shape == (FULL.points, 4)
    mesh = np.meshgrid(*(np.asarray(a.values) for a in FULL.axes), indexing="ij")
    np.testing.assert_array_equal(coords, np.column_stack([m.ravel() for m in mesh]))
    np.testing.assert_array_equal(FULL.coordinates(100, 120), coords[100:120])
    assert [a.column for a in FULL.axes] == [
        "k_T N m/rad",
        "payload kg",
        "theta_2 deg",
        "theta_3 deg",
    ]


def test_the_arm_of_a_pair_has_its_stiffness_and_payload_and_nothing_else_changed():
    arm = FULL.arm(3)  # stiffness 1e5, payload 5 kg (C order over the two axes)
    assert arm.joints[1].stiffness == arm.joints[2].stiffness == 1e5
    assert arm.links[-1].tip_mass == 5.0 and arm.joints[0] == THREE_LINK.joints[0]
    assert [j.angle_deg for j in arm.joints] == [j.angle_deg for j in THREE_LINK.joints]
    assert arm.links[:-1] == THREE_LINK.links[:-1]
    assert arm.links[-1].tip_inertia == THREE_LINK.links[-1].tip_inertia
    assert FULL.arm(4).joints[1].stiffness == 1e7 and FULL.arm(4).links[-1].tip_mass == 0.0


def test_a_chunk_is_analytic_sweep_of_the_arm_of_each_pair_it_touches():
    # points 15 .. 44: the last 5 postures of pair 0, all 20 of pair 1, the first 5 of pair 2
    table = FULL.posture_table()
    expected = np.vstack(
        [
            analytic.sweep(FULL.arm(0), table[15:], theory="euler-bernoulli", modes=2),
            analytic.sweep(FULL.arm(1), table, theory="euler-bernoulli", modes=2),
            analytic.sweep(FULL.arm(2), table[:5], theory="euler-bernoulli", modes=2),
        ]
    )
    np.testing.assert_array_equal(evaluate_chunk(FULL, Chunk(0, 15, 45)), expected)
    with pytest.raises(ValueError, match="outside"):
        evaluate_chunk(FULL, Chunk(0, 110, 121))


def test_without_posture_axes_every_point_is_in_the_arms_own_posture():
    grid = SweepGrid(TWO_LINK, "timoshenko", 3, stiffness=(1e3, 1e5, 1e7))
    np.testing.assert_array_equal(grid.posture_table(), [TWO_LINK.angles_deg[1:]])
    np.testing.assert_array_equal(
        evaluate_chunk(grid, chunks(grid, 2)[0]),
        np.vstack([analytic.sweep(grid.arm(p), grid.posture_table(), modes=3) for p in (0, 1)]),
    )


@pytest.mark.parametrize("size", [1, 50, 64, 100, 192, 1000, MAX_GRID_POINTS])
@pytest.mark.parametrize("batch", [None, 1, 5, 64, 100])
def test_chunks_cover_the_grid_once_and_start_each_arms_call_on_a_batch(size, batch):
    cut = chunks(GRID, size, batch=batch)
    starts = np.array([c.start for c in cut])
    stops = np.array([c.stop for c in cut])
    assert starts[0] == 0 and stops[-1] == GRID.points
    np.testing.assert_array_equal(starts[1:], stops[:-1])  # contiguous, no overlap
    assert [c.index for c in cut] == list(range(len(cut)))
    per_arm = GRID.postures_per_arm
    block = per_arm if batch is None else min(batch, per_arm)
    # where a chunk starts inside an arm's postures, it starts on one of its batches
    assert np.all((starts % per_arm) % block == 0)
    assert all(c.size <= max(size, block) for c in cut)


def test_default_chunks_give_each_worker_several_and_stay_bounded():
    assert default_chunk_size(4_000, 2) == 500
    assert default_chunk_size(10, 8) == 1
    assert default_chunk_size(10**7, 2) == 1024


def test_a_chunked_serial_run_equals_the_serial_sweep_bitwise():
    # 100-point chunks are cut to whole 64-posture batches, some of them across two arms
    result = run_serial(GRID, chunk_size=192)
    assert result.complete and result.chunks > 1
    np.testing.assert_array_equal(result.frequencies_hz, grid_reference())
    assert result.values().shape == (2, 7, 11, 6)
    assert posture_batch() is not None  # the exact solver still says its batch


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"postures": ((0.0, 1.0),)}, "one axis for each"),
        ({"postures": ((), ())}, "non-empty"),
        ({"postures": ((0.0, np.nan), (0.0,))}, "finite"),
        ({"stiffness": (-1.0,)}, ">= 0"),
        ({"payload": (np.inf,)}, "finite"),
        ({"stiffness": (1.0,), "joints": (4,)}, "joint numbers in 1..3"),
        ({"stiffness": (1.0,), "joints": (1, 1)}, "distinct"),
        ({}, "at least one axis"),
        ({"modes": 0, "payload": (1.0,)}, "modes"),
        ({"theory": "string", "payload": (1.0,)}, "theory"),
        ({"stiffness": tuple(range(10_001)), "payload": tuple(range(1_000))}, "at most"),
    ],
)
def test_bad_grids_are_refused_naming_the_field(kwargs, match):
    args = {"theory": "timoshenko", "modes": 3, **kwargs}
    with pytest.raises(ValueError, match=match):
        SweepGrid(THREE_LINK, **args)
