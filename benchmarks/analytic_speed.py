"""Speed of the exact dynamic-stiffness solver (analytic.dynamic_stiffness).

- 10 modes of the three-link industrial arm (cases/three_link_industrial.toml) at
  theta_2 = theta_3 = 45 and 90 deg, every theory: the frequencies and member coefficients
  alone (``analytic.natural_modes``), and the whole ``analytic.solve`` (plus the mode shapes
  at the stations and the axial energy shares, computed in analytic.shapes), beside the
  paper's characteristic-matrix method for scale;
- 200 modes of the ten-link chain of tests/analytic/test_many_modes.py (L/h 5 to 500, random
  posture, seed 2024), every theory;
- a sweep of 1000 random postures of the three-link arm (theta_2, theta_3 uniform in
  (-150, 150) deg, seed 7), 10 modes each (``analytic.sweep``), Timoshenko;
- a posture map (32 x 32 grid of theta_2, theta_3, first 6 frequencies) through
  ``analytic.sweep``, serial and split over two processes;
- 10 modes against the number of links (1 ... 50 copies of the arm's first link, random
  posture), with the fitted exponent of time against links.

Times are medians of repeated runs after a warm-up, with BLAS on one thread (as
``analytic.natural_modes`` runs). Run with ``python -m benchmarks.analytic_speed``;
:func:`measure` returns the numbers as a dict; ``python -m benchmarks.analytic_speed
--profile`` prints a cProfile summary of 50 runs of each method on the three-link arm.

Where the time went before the speed work (cProfile, 50 runs, Timoshenko, theta = (45, 90)):

- dynamic stiffness, ``natural_modes`` 13-15 ms: 9-10 count batches (239 frequencies), each
  0.5 ms fixed plus 7 us a frequency; ``evaluate_members`` 0.59 of 0.99 s (its Van Loan
  8x8 Pade exponential 0.18 s, the closed-form pairs 0.07 s, numpy.stack/tile 0.08 s),
  the per-matrix Python loop over ``dsytrf`` 0.11 s, the bordering 0.07 s, ``dof_map``
  1 ms a call (it evaluates the members twice to scale the DOFs); the dense assembly
  G^T K G grows like n^3 (891 ms for 50 links, exponent 1.8 from 10 to 50 links);
- ``solve`` adds 10-25 ms: ``analytic.member.basis.member_states`` calls scipy's ``expm`` once
  per (frequency, station) matrix (33 000 calls, 0.43 of 1.79 s) in the low regime;
- paper method 15-19 ms: the pencil eigenvalues of the local models 0.15 of 0.94 s, the
  wavenumbers recomputed per distinct member and call 0.08 s, the end states 0.27 s.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

import analytic
from benchmarks.timing import median_call, time_call
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case
from flexmodes.blas import one_blas_thread

CASE = Path(__file__).resolve().parents[1] / "cases" / "three_link_industrial.toml"
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")
POSTURES = (45.0, 90.0)


def ten_link_chain(seed: int = 2024) -> Manipulator:
    """The ten-link chain of tests/analytic/test_many_modes.py (same construction, same seed)."""
    rng = np.random.default_rng(seed)
    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
    slender = np.geomspace(5.0, 500.0, 10)
    rng.shuffle(slender)
    links = []
    for s in slender:
        length = float(rng.uniform(0.4, 1.0)) * (2.0 if s < 10 else 1.0)
        links.append(
            Link(
                length=length,
                material=alu,
                section=Rectangle(width=0.04, thickness=length / float(s)),
                tip_mass=float(rng.uniform(0.05, 1.0)),
                tip_inertia=float(rng.uniform(1e-5, 1e-3)),
            )
        )
    joints = [Joint()] + [Joint(angle_deg=float(rng.uniform(-150, 150))) for _ in range(9)]
    return Manipulator(name="ten-link chain", links=tuple(links), joints=tuple(joints))


def chain_of(n: int, seed: int = 1) -> Manipulator:
    """n copies of the industrial arm's first link (box, 1.2 m, 8 kg motor), random posture."""
    base = load_case(CASE)
    rng = np.random.default_rng(seed)
    joints = [Joint()] + [Joint(angle_deg=float(rng.uniform(-150, 150))) for _ in range(n - 1)]
    return Manipulator(name=f"{n} links", links=(base.links[0],) * n, joints=tuple(joints))


def _posture_grid(points: int) -> np.ndarray:
    t = np.linspace(-150.0, 150.0, points)
    return np.array([[a, b] for a in t for b in t])


def _sweep_part(angles: np.ndarray) -> np.ndarray:
    base = load_case(CASE)
    return analytic.sweep(base, angles, theory="timoshenko", modes=6)


def measure(
    *, repeats: int = 21, sweep: int = 1000, links: tuple[int, ...] = (1, 2, 3, 5, 10, 20, 50)
) -> dict[str, Any]:
    """Median wall times (s) with min-max spread, and work counts, of the benchmark's runs.

    Parameters
    ----------
    repeats : int
        Timed runs per item (after one warm-up); the chain takes max(3, repeats // 5).
    sweep : int
        Postures in the random sweep (10 modes each); the posture map is a 32 x 32 grid of
        (theta_2, theta_3) in [-150, 150] deg, first 6 frequencies, serial and on two
        processes.
    links : tuple of int
        Chain lengths of the scaling study (10 modes each, Timoshenko).

    Returns
    -------
    dict
        ``three_link``: {theory: {posture: {"natural_modes", "natural_modes_min",
        "natural_modes_max", "solve", "solve_min", "solve_max", "paper", "batches",
        "evaluations"}}}; ``chain``: {theory: {...}}; ``sweep``; ``posture_map``:
        {"postures", "serial_per_s", "two_process_per_s"}; ``scaling``: {"links",
        "seconds", "exponent"} (least-squares slope of log time on log links over 3 ... 50).
    """
    out: dict[str, Any] = {"three_link": {}, "chain": {}, "sweep": {}}
    base = load_case(CASE)
    with one_blas_thread():
        for theory in THEORIES:
            row = {}
            for angle in POSTURES:
                arm = base.with_angles([angle, angle])
                nm, found = time_call(
                    lambda arm=arm, th=theory: analytic.natural_modes(arm, theory=th, modes=10),
                    repeats=repeats,
                )
                so, _ = time_call(
                    lambda arm=arm, th=theory: analytic.solve(arm, theory=th, modes=10),
                    repeats=repeats,
                )
                t_paper, _ = median_call(
                    lambda arm=arm, th=theory: analytic.natural_modes(
                        arm, theory=th, modes=10, method="paper"
                    ),
                    repeats=max(3, repeats // 3),
                )
                row[f"{angle:g}"] = {
                    "natural_modes": nm.median_s,
                    "natural_modes_min": nm.min_s,
                    "natural_modes_max": nm.max_s,
                    "solve": so.median_s,
                    "solve_min": so.min_s,
                    "solve_max": so.max_s,
                    "paper": t_paper,
                    "batches": found.details["count_batches"],
                    "evaluations": found.details["count_evaluations"],
                }
            out["three_link"][theory] = row
        chain = ten_link_chain()
        for theory in THEORIES:
            t, found = median_call(
                lambda theory=theory: analytic.natural_modes(chain, theory=theory, modes=200),
                repeats=max(3, repeats // 5),
            )
            out["chain"][theory] = {
                "natural_modes": t,
                "batches": found.details["count_batches"],
                "evaluations": found.details["count_evaluations"],
                "omega_max": float(found.omega[-1]),
                "cut_off_passed": sum(
                    1 for link in chain.links if link.cutoff_omega < found.omega[-1]
                ),
            }
        rng = np.random.default_rng(7)
        angles = rng.uniform(-150.0, 150.0, size=(sweep, 2))
        analytic.sweep(base, angles[:1], theory="timoshenko", modes=10)
        start = time.perf_counter()
        analytic.sweep(base, angles, theory="timoshenko", modes=10)
        total = time.perf_counter() - start
        out["sweep"] = {"postures": sweep, "total": total, "per_posture": total / sweep}
        seconds = []
        for n in links:
            arm = chain_of(n)
            t, _ = median_call(
                lambda arm=arm: analytic.natural_modes(arm, theory="timoshenko", modes=10),
                repeats=max(3, repeats // 5),
            )
            seconds.append(t)
        sel = np.array(links) >= 3
        slope = np.polyfit(np.log(np.array(links)[sel]), np.log(np.array(seconds)[sel]), 1)[0]
        out["scaling"] = {"links": list(links), "seconds": seconds, "exponent": float(slope)}
    grid = _posture_grid(32)
    _sweep_part(grid[:2])
    start = time.perf_counter()
    _sweep_part(grid)
    serial = time.perf_counter() - start
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_sweep_part, [grid[:2], grid[2:4]]))  # warm-up of both workers
        start = time.perf_counter()
        parts = list(pool.map(_sweep_part, np.array_split(grid, 2)))
        parallel = time.perf_counter() - start
    assert sum(p.shape[0] for p in parts) == grid.shape[0]
    out["posture_map"] = {
        "postures": int(grid.shape[0]),
        "serial_per_s": grid.shape[0] / serial,
        "two_process_per_s": grid.shape[0] / parallel,
    }
    return out


def profile(*, runs: int = 50) -> str:
    """cProfile summary (top 25 by own time) of ``runs`` calls of each method's
    ``natural_modes`` and of ``solve`` on the three-link arm at (45, 90) deg, Timoshenko."""
    import cProfile
    import io
    import pstats

    arm = load_case(CASE).with_angles([45.0, 90.0])
    text = io.StringIO()
    with one_blas_thread():
        for label, call in (
            (
                "dynamic-stiffness natural_modes",
                lambda: analytic.natural_modes(arm, theory="timoshenko", modes=10),
            ),
            ("dynamic-stiffness solve", lambda: analytic.solve(arm, theory="timoshenko", modes=10)),
            (
                "paper natural_modes",
                lambda: analytic.natural_modes(arm, theory="timoshenko", modes=10, method="paper"),
            ),
        ):
            call()
            prof = cProfile.Profile()
            prof.enable()
            for _ in range(runs):
                call()
            prof.disable()
            text.write(f"\n== {label}, {runs} runs ==\n")
            pstats.Stats(prof, stream=text).sort_stats("tottime").print_stats(25)
    return text.getvalue()


def main() -> None:
    """Print the table (or, with ``--profile``, the profile)."""
    import sys

    if "--profile" in sys.argv[1:]:
        print(profile())
        return
    res = measure()
    print("10 modes, three-link arm (median ms)")
    print(
        f"{'theory':16s} {'theta':>6s} {'natural_modes':>14s} {'solve':>8s} {'paper':>8s}"
        f" {'batches':>8s} {'freqs':>6s}"
    )
    for theory, rows in res["three_link"].items():
        for angle, r in rows.items():
            print(
                f"{theory:16s} {angle:>6s} {1e3 * r['natural_modes']:14.2f} "
                f"{1e3 * r['solve']:8.2f} {1e3 * r['paper']:8.2f} {r['batches']:8d} "
                f"{r['evaluations']:6d}   (natural_modes {1e3 * r['natural_modes_min']:.2f}"
                f"-{1e3 * r['natural_modes_max']:.2f}, solve {1e3 * r['solve_min']:.2f}"
                f"-{1e3 * r['solve_max']:.2f})"
            )
    print("\n200 modes, ten-link chain (median s)")
    for theory, r in res["chain"].items():
        print(
            f"{theory:16s} {r['natural_modes']:8.3f} s  batches {r['batches']}, frequencies "
            f"{r['evaluations']}, omega_200 {r['omega_max']:.4g} rad/s, "
            f"{r['cut_off_passed']} links past their cut-off"
        )
    sw = res["sweep"]
    print(
        f"\nsweep of {sw['postures']} postures, 10 modes each: {sw['total']:.2f} s "
        f"({1e3 * sw['per_posture']:.2f} ms a posture)"
    )
    pm = res["posture_map"]
    print(
        f"posture map ({pm['postures']} postures, 6 modes, analytic.sweep): "
        f"{pm['serial_per_s']:.0f} postures/s serial, {pm['two_process_per_s']:.0f} on two "
        "processes"
    )
    sc = res["scaling"]
    print(
        "\n10 modes against links (median ms): "
        + ", ".join(f"{n}: {1e3 * t:.1f}" for n, t in zip(sc["links"], sc["seconds"], strict=True))
        + f"; fitted exponent (3 ... {sc['links'][-1]} links) {sc['exponent']:.2f}"
    )


if __name__ == "__main__":
    main()
