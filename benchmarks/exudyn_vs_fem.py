"""exudyn against the in-house FE: build, linearise and solve times, and the default mesh.

Timing: the three-link industrial arm (cases/three_link_industrial.toml) at theta = (45, 90)
deg, the 10 lowest modes, both theories. exudyn at its default mesh and at EQUAL_MESH
elements a link (fem.exudyn_model: the pre-solve that chooses the mesh, build the items,
linearise them in pieces with ComputeLinearizedSystem, solve in coordinates relative to each
link's rigid motion; the second mesh of the error estimate and the axial stiffness for the
energy shares timed apart), and the in-house FE (fem.assemble, fem.eigen, fem.solve)
at the mesh with the same number of unknowns (the exudyn model's reduced size against fem's
n_dof). Times are medians of repeated runs after a warm-up.

Default mesh: for every bundled case (cases/*.toml), both theories, the file's posture,
theta_2 .. theta_n = 0, 45, 90 deg for the multi-link ones and (45, 90), (90, -90) for the
three-link arm, the largest relative error of the first 10 frequencies at the default mesh
against the exact solver (``flexmodes.solvers.solve(..., solver="analytic")``), beside the
error of the former fixed mesh of 112 elements a link, the estimated rounding noise and the
cost of the pre-solve (see :func:`default_mesh_study`).

Run with ``python -m benchmarks.exudyn_vs_fem``; :func:`measure` and
:func:`default_mesh_study` return the numbers as dicts.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

import fem
from benchmarks.timing import median_call
from fem import exudyn_model as em
from flexmodes.cases import load_case
from flexmodes.model import Manipulator
from flexmodes.solvers import solve as solve_with

CASES = Path(__file__).resolve().parents[1] / "cases"
CASE = CASES / "three_link_industrial.toml"
POSTURE = (45.0, 90.0)
THEORIES = ("timoshenko", "euler-bernoulli")
MODES = 10
#: The issue's requirement for the default mesh.
TARGET = 1e-5
#: The fixed mesh the default was before it was chosen per case, for comparison.
FORMER_DEFAULT = 112
#: A given mesh, timed beside the default one: the fixed cost of exudyn's solve at equal mesh
#: (29 elements a link: 10 ms build, 25 ms linearisation, 19 ms eigen solution).
EQUAL_MESH = 29


def _fem_elements_for(arm: Manipulator, theory: str, unknowns: int) -> int:
    """The fem mesh whose number of DOFs is closest to ``unknowns`` (n_dof is linear in it)."""
    per = (
        fem.assemble(arm, theory=theory, elements=2).n_dof
        - fem.assemble(arm, theory=theory, elements=1).n_dof
    )
    base = fem.assemble(arm, theory=theory, elements=1).n_dof - per
    return max(1, round((unknowns - base) / per))


def _measure_theory(
    arm: Manipulator, theory: str, elements: int | None, repeats: int, modes: int
) -> dict[str, Any]:
    t_mesh = 0.0
    if elements is None:
        t_mesh, mesh = median_call(
            partial(em.default_mesh, arm, theory=theory, modes=modes), repeats=repeats
        )
        elements = mesh.elements
    t_build, model = median_call(
        partial(em.build, arm, theory=theory, elements=elements), repeats=repeats
    )
    t_lin, lin = median_call(partial(em.linearise, model), repeats=repeats)
    t_eig, found = median_call(partial(em.eigen, model, lin, modes=modes), repeats=repeats)
    t_estimate, _ = median_call(
        partial(em.estimate_error, arm, theory=theory, elements=model.elements, found=found),
        repeats=repeats,
    )
    t_axial, _ = median_call(partial(em.axial_energy_fraction, model, lin, found), repeats=repeats)
    t_total, result = median_call(
        partial(em.solve, arm, theory=theory, modes=modes, elements=None if t_mesh else elements),
        repeats=repeats,
    )
    n_fem = _fem_elements_for(arm, theory, found.reduced_size)
    t_asm, fem_model = median_call(
        partial(fem.assemble, arm, theory=theory, elements=n_fem), repeats=repeats
    )
    t_fem_eig, _ = median_call(partial(fem.eigen, fem_model, modes=modes), repeats=repeats)
    t_fem_total, fem_result = median_call(
        partial(fem.solve, arm, theory=theory, modes=modes, elements=n_fem), repeats=repeats
    )
    diff = np.abs(result.frequencies_hz / fem_result.frequencies_hz - 1.0).max()
    return {
        "exudyn": {
            "elements": list(model.elements),
            "mesh_s": t_mesh,
            "coordinates": model.n_coordinates,
            "constraints": model.n_constraints,
            "unknowns": found.reduced_size,
            "build_s": t_build,
            "linearise_s": t_lin,
            "solve_s": t_eig,
            "estimate_s": t_estimate,
            "axial_energy_s": t_axial,
            "total_s": t_total,
        },
        "fem": {
            "elements_per_link": n_fem,
            "unknowns": fem_model.n_dof,
            "assemble_s": t_asm,
            "solve_s": t_fem_eig,
            "total_s": t_fem_total,
        },
        "max_relative_difference": float(diff),
    }


def measure(*, elements: int | None = None, repeats: int = 5, modes: int = MODES) -> dict[str, Any]:
    """Median times (s) of exudyn's steps and of the in-house FE at the same DOF count.

    ``elements`` None is exudyn's default mesh (:func:`fem.exudyn_model.default_mesh`).
    exudyn: ``mesh_s`` (the pre-solve choosing the default mesh; 0 for a given mesh),
    ``build_s`` (items and Assemble), ``linearise_s`` (ComputeLinearizedSystem),
    ``solve_s`` (the coordinates relative to each link's rigid motion, the reduction, eigsh,
    Rayleigh quotients), ``estimate_s`` (the second mesh of the frequency error estimate),
    ``axial_energy_s`` (axial stiffness from one element a link), ``total_s``
    (:func:`fem.exudyn_model.solve`, all of it with the pre-solve and the mode shapes). fem:
    ``assemble_s``, ``solve_s`` (fem.eigen), ``total_s`` (fem.solve).

    Returns
    -------
    dict
        ``{"case", "posture", "modes", "repeats", theory: {"exudyn": {...}, "fem": {...},
        "max_relative_difference"}}``.
    """
    arm = load_case(CASE).with_angles(list(POSTURE))
    out: dict[str, Any] = {"case": arm.name, "posture": POSTURE, "modes": modes, "repeats": repeats}
    for theory in THEORIES:
        out[theory] = _measure_theory(arm, theory, elements, repeats, modes)
    return out


def _postures(arm: Manipulator) -> list[tuple[str, Manipulator]]:
    out = [("file", arm)]
    if arm.n_links > 1:
        out += [(f"{a:g}", arm.with_angles([a] * (arm.n_links - 1))) for a in (0.0, 45.0, 90.0)]
    if arm.n_links == 3:
        out += [(f"{a:g},{b:g}", arm.with_angles([a, b])) for a, b in ((45.0, 90.0), (90.0, -90.0))]
    return out


def default_mesh_study(*, former: int = FORMER_DEFAULT) -> dict[str, Any]:
    """Errors of exudyn's default mesh against the exact solver on every bundled case.

    Returns
    -------
    dict
        ``{"target", "former", "modes", "rows": [{"case", "theory", "posture", "elements",
        "error", "worst_mode", "error_former", "worst_mode_former", "noise", "presolve_s",
        "total_s"}]}``: errors relative, the largest of the first 10 frequencies; ``noise``
        the largest estimated relative rounding noise of them at the default mesh
        (``details["frequency_noise"]``); ``presolve_s`` the pre-solve's time and
        ``total_s`` that of the whole default solve, s.
    """
    rows = []
    for path in sorted(CASES.glob("*.toml")):
        base = load_case(path)
        for theory in THEORIES:
            for label, arm in _postures(base):
                exact = solve_with(arm, solver="analytic", theory=theory, modes=MODES)
                result = em.solve(arm, theory=theory, modes=MODES)
                fixed = em.solve(arm, theory=theory, modes=MODES, elements=former)
                error = np.abs(result.frequencies_hz / exact.frequencies_hz - 1.0)
                error_former = np.abs(fixed.frequencies_hz / exact.frequencies_hz - 1.0)
                noise = np.asarray(result.details["frequency_noise"], dtype=float)
                rows.append(
                    {
                        "case": path.name,
                        "theory": theory,
                        "posture": label,
                        "elements": result.details["elements"],
                        "error": float(error.max()),
                        "worst_mode": int(error.argmax()) + 1,
                        "error_former": float(error_former.max()),
                        "worst_mode_former": int(error_former.argmax()) + 1,
                        "noise": float(np.nanmax(noise)),
                        "presolve_s": result.details["time_mesh_s"],
                        "total_s": result.elapsed_s,
                    }
                )
    return {"target": TARGET, "former": former, "modes": MODES, "rows": rows}


def _print_timing(timing: dict[str, Any]) -> None:
    print(
        f"{timing['case']} at theta = {timing['posture']}, {timing['modes']} modes, "
        f"medians of {timing['repeats']} runs after a warm-up (s)"
    )
    head = f"{'theory':16} {'solver':7} {'elements':>10} {'unknowns':>8} " + " ".join(
        f"{h:>10}" for h in ("mesh", "build", "linearise", "solve", "estimate", "axial", "total")
    )
    print(head)
    for theory in THEORIES:
        e, f = timing[theory]["exudyn"], timing[theory]["fem"]
        elements = "/".join(str(n) for n in e["elements"])
        print(
            f"{theory:16} {'exudyn':7} {elements:>10} {e['unknowns']:8d} {e['mesh_s']:10.4f} "
            f"{e['build_s']:10.4f} {e['linearise_s']:10.4f} {e['solve_s']:10.4f} "
            f"{e['estimate_s']:10.4f} {e['axial_energy_s']:10.4f} {e['total_s']:10.4f}"
        )
        print(
            f"{theory:16} {'fem':7} {f['elements_per_link']:10d} {f['unknowns']:8d} {'-':>10} "
            f"{f['assemble_s']:10.4f} {'-':>10} {f['solve_s']:10.4f} {'-':>10} {'-':>10} "
            f"{f['total_s']:10.4f}"
        )
        print(
            f"{'':16} max |f_exudyn / f_fem - 1| = {timing[theory]['max_relative_difference']:.2e}"
        )


def main() -> None:
    """Print the timing table and the default-mesh study."""
    for elements in (None, EQUAL_MESH):
        _print_timing(measure(elements=elements))
    study = default_mesh_study()
    print()
    print(
        f"default mesh: largest relative error of the first {study['modes']} frequencies "
        f"against the exact solver (target {study['target']:.0e}), beside the former fixed "
        f"mesh of {study['former']} elements a link; noise = estimated rounding noise; "
        "pre-solve and total time of the default solve (ms)"
    )
    print(
        f"{'case':28} {'theory':16} {'posture':>9} {'elements':>14} {'error':>9} {'mode':>4} "
        f"{'err ' + str(study['former']):>9} {'mode':>4} {'noise':>9} {'pre':>5} {'total':>6}"
    )
    for r in study["rows"]:
        flag = "" if r["error"] <= study["target"] else "  above target"
        elements = "/".join(str(n) for n in r["elements"])
        print(
            f"{r['case']:28} {r['theory']:16} {r['posture']:>9} {elements:>14} "
            f"{r['error']:9.2e} {r['worst_mode']:4d} {r['error_former']:9.2e} "
            f"{r['worst_mode_former']:4d} {r['noise']:9.2e} {1e3 * r['presolve_s']:5.0f} "
            f"{1e3 * r['total_s']:6.0f}{flag}"
        )


if __name__ == "__main__":
    main()
