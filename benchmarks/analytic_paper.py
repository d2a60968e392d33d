"""How fast the paper's exact method is: time to the first 10 and the first 50 frequencies.

The three-link industrial arm (cases/three_link_industrial.toml) at theta = (45, 90) deg, each
theory; medians of repeated runs after a warm-up, on one thread (BLAS limited to one thread
by :func:`flexmodes.blas.one_blas_thread`). ``natural_modes`` is the root search with its null
vectors and residuals; ``solve`` adds the mode shapes at the stations and the energy shares
(analytic.shapes). The aim: 10 modes in under 20 ms on one core.

Run with ``python -m benchmarks.analytic_paper``; :func:`measure` returns the numbers as a dict.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import analytic
from analytic.paper import natural_modes
from benchmarks.timing import median_call
from flexmodes.blas import one_blas_thread
from flexmodes.cases import load_case
from flexmodes.model import THEORIES, Manipulator

CASE = Path(__file__).resolve().parents[1] / "cases" / "three_link_industrial.toml"
POSTURE = (45.0, 90.0)
MODES = (10, 50)
AIM_S = 0.020


def _arm() -> Manipulator:
    return load_case(CASE).with_angles(list(POSTURE))


def measure(
    *,
    repeats: int = 21,
    modes: tuple[int, ...] = MODES,
    theories: tuple[str, ...] = THEORIES,
) -> dict[str, Any]:
    """Median wall times (s) of the paper's method on the three-link arm.

    Returns
    -------
    dict
        ``{"case", "posture_deg", "repeats", "aim_s", "runs": [...]}``; each run has
        ``theory``, ``modes``, ``natural_modes_s``, ``solve_s``, ``grid_points``,
        ``evaluations`` (characteristic matrices formed), ``suspect_windows`` and
        ``highest_hz``.
    """
    arm = _arm()
    runs = []
    with one_blas_thread():
        for theory in theories:
            for n in modes:
                t_modes, found = median_call(
                    lambda n=n, theory=theory: natural_modes(arm, theory=theory, modes=n),
                    repeats=repeats,
                )
                t_solve, _ = median_call(
                    lambda n=n, theory=theory: analytic.solve(
                        arm, theory=theory, modes=n, method="paper"
                    ),
                    repeats=max(3, repeats // 4),
                )
                runs.append(
                    {
                        "theory": theory,
                        "modes": n,
                        "natural_modes_s": t_modes,
                        "solve_s": t_solve,
                        "grid_points": found.details["grid_points"],
                        "evaluations": found.details["evaluations"],
                        "suspect_windows": found.details["suspect_windows"],
                        "highest_hz": float(found.omega[-1] / (2 * 3.141592653589793)),
                    }
                )
    return {
        "case": str(CASE.name),
        "posture_deg": POSTURE,
        "repeats": repeats,
        "aim_s": AIM_S,
        "runs": runs,
    }


def main() -> None:
    """Print the table."""
    result = measure()
    print(
        f"analytic paper method, {result['case']} at theta = {result['posture_deg']} deg, "
        f"median of {result['repeats']} runs after a warm-up, one thread"
    )
    head = (
        f"{'theory':<16} {'modes':>5} {'natural_modes':>14} {'solve':>10} {'grid':>6} "
        f"{'matrices':>9} {'windows':>8} {'highest':>12}"
    )
    print(head)
    print("-" * len(head))
    for r in result["runs"]:
        print(
            f"{r['theory']:<16} {r['modes']:>5} {r['natural_modes_s'] * 1e3:>11.1f} ms "
            f"{r['solve_s'] * 1e3:>7.1f} ms {r['grid_points']:>6} {r['evaluations']:>9} "
            f"{r['suspect_windows']:>8} {r['highest_hz']:>9.1f} Hz"
        )
    ten = [r["natural_modes_s"] for r in result["runs"] if r["modes"] == 10]
    verdict = "met" if max(ten) < result["aim_s"] else "not met"
    print(f"aim: 10 modes in under {result['aim_s'] * 1e3:.0f} ms: {verdict}")


if __name__ == "__main__":
    main()
