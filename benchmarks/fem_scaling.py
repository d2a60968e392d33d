"""How the fem solver scales: assembly and eigen-solve time against mesh size.

The three-link industrial arm (cases/three_link_industrial.toml) at theta = (45, 90) deg, the
10 lowest modes, 16 ... 4096 elements a link plus the mesh that first reaches 1e5 DOFs. Times
are medians of repeated runs after a warm-up. Also: the relative accuracy of the frequencies at
each mesh against a Richardson-extrapolated reference, and the elements a link needed for 1e-6
on the first 10 modes.

Run with ``python -m benchmarks.fem_scaling``; :func:`measure` returns the numbers as a dict for
a combined benchmark.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

import fem
from benchmarks.timing import median_call
from flexmodes.cases import load_case
from flexmodes.model import Manipulator

CASE = Path(__file__).resolve().parents[1] / "cases" / "three_link_industrial.toml"
POSTURE = (45.0, 90.0)
ELEMENTS = (16, 64, 256, 1024, 4096)
TARGET_DOF = 100_000
ACCURACY = 1e-6
CANDIDATES = (4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256)


def _arm() -> Manipulator:
    return load_case(CASE).with_angles(list(POSTURE))


def _frequencies(arm: Manipulator, theory: str, elements: int, modes: int) -> np.ndarray:
    model = fem.assemble(arm, theory=theory, elements=elements)
    return fem.eigen(model, modes=modes).frequencies_hz


def reference_frequencies(arm: Manipulator, theory: str, modes: int = 10) -> np.ndarray:
    """Richardson extrapolation from 512 and 1024 elements a link, f* = (16 f_1024 - f_512)/15."""
    coarse = _frequencies(arm, theory, 512, modes)
    fine = _frequencies(arm, theory, 1024, modes)
    return (16.0 * fine - coarse) / 15.0


def elements_for_accuracy(
    arm: Manipulator, theory: str, reference: np.ndarray, *, accuracy: float = ACCURACY
) -> int | None:
    """Fewest elements a link (of :data:`CANDIDATES`) with all frequencies within ``accuracy``."""
    for n in CANDIDATES:
        f = _frequencies(arm, theory, n, len(reference))
        if np.max(np.abs(f / reference - 1.0)) < accuracy:
            return n
    return None


def measure(
    *,
    elements: tuple[int, ...] = ELEMENTS,
    theory: str = "timoshenko",
    modes: int = 10,
    repeats: int = 5,
    include_target: bool = True,
) -> dict[str, Any]:
    """Assembly and solve times of the three-link arm.

    Parameters
    ----------
    elements : tuple of int
        Elements a link to time.
    theory : str
    modes : int
    repeats : int
        Timed runs per mesh (after one warm-up); medians are reported.
    include_target : bool
        Also time the smallest mesh with at least :data:`TARGET_DOF` DOFs.

    Returns
    -------
    dict
        ``rows`` (one dict a mesh: elements, n_dof, assemble_s, eigen_s, total_s,
        us_per_dof, max_rel_error, eigen_path), ``scaling_exponent`` (slope of log total time
        against log DOFs from 256 elements a link up), ``elements_for_1e-6`` (per theory),
        ``case``, ``posture_deg``, ``theory``, ``modes``, ``repeats``.
    """
    arm = _arm()
    reference = reference_frequencies(arm, theory, modes)
    meshes = list(elements)
    if include_target:
        per_link = fem.assemble(arm, theory=theory, elements=64).n_dof / 64
        meshes.append(math.ceil(TARGET_DOF / per_link))
    rows = []
    for n in meshes:
        t_asm, model = median_call(
            lambda n=n: fem.assemble(arm, theory=theory, elements=n), repeats=repeats
        )
        t_eig, sol = median_call(lambda model=model: fem.eigen(model, modes=modes), repeats=repeats)
        total = t_asm + t_eig
        rows.append(
            {
                "elements": n,
                "n_dof": model.n_dof,
                "assemble_s": t_asm,
                "eigen_s": t_eig,
                "total_s": total,
                "us_per_dof": 1e6 * total / model.n_dof,
                "max_rel_error": float(np.max(np.abs(sol.frequencies_hz / reference - 1.0))),
                "eigen_path": sol.path,
            }
        )
    big = [r for r in rows if r["elements"] >= 256]
    exponent = None
    if len(big) >= 2:
        exponent = float(
            np.polyfit(np.log([r["n_dof"] for r in big]), np.log([r["total_s"] for r in big]), 1)[0]
        )
    needed = {}
    for th in ("timoshenko", "euler-bernoulli", "inextensible"):
        ref = reference if th == theory else reference_frequencies(arm, th, modes)
        needed[th] = elements_for_accuracy(arm, th, ref)
    return {
        "case": arm.name,
        "posture_deg": POSTURE,
        "theory": theory,
        "modes": modes,
        "repeats": repeats,
        "rows": rows,
        "scaling_exponent": exponent,
        "elements_for_1e-6": needed,
    }


def main() -> None:
    """Print the measurements as a table."""
    out = measure()
    print(
        f"{out['case']}, theta = {out['posture_deg']} deg, {out['theory']}, {out['modes']} modes, "
        f"median of {out['repeats']} after a warm-up"
    )
    print(
        f"{'el/link':>8} {'DOF':>8} {'assemble s':>11} {'eigen s':>9} {'total s':>9} "
        f"{'us/DOF':>8} {'max rel err':>12} {'path':>7}"
    )
    for r in out["rows"]:
        print(
            f"{r['elements']:>8d} {r['n_dof']:>8d} {r['assemble_s']:>11.4f} {r['eigen_s']:>9.4f} "
            f"{r['total_s']:>9.4f} {r['us_per_dof']:>8.2f} {r['max_rel_error']:>12.1e} "
            f"{r['eigen_path']:>7}"
        )
    print(
        f"scaling exponent of total time in DOFs, from 256 elements a link: "
        f"{out['scaling_exponent']:.3f}"
    )
    print(f"elements a link for 1e-6 on the first {out['modes']} modes: {out['elements_for_1e-6']}")


if __name__ == "__main__":
    main()
