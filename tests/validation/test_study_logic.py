"""Study logic against closed forms: fitted slopes, elements needed, the drop stiffness,
Delta%, and the cross-checks' verdicts (which must fail when the data say so).

The "solvers" here are the ``closed_form_runner`` fixture: frequencies written out in each
test, so every expected value is exact.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexmodes.cases import load_case
from validation.bundled import cases_dir
from validation.checks import FEM_REL_TOL
from validation.studies.base import make_variant
from validation.studies.convergence import (
    NOISE_MARGIN,
    ConvergenceSpec,
    convergence,
    elements_needed,
    fit_slopes,
    rounding_noise,
)
from validation.studies.convergence import checks as convergence_checks
from validation.studies.joint_stiffness import SweepSpec, joint_stiffness_sweep
from validation.studies.joint_stiffness import checks as sweep_checks
from validation.studies.solvers import Candidate, SolversSpec, solvers_compared
from validation.studies.solvers import checks as solver_checks
from validation.studies.solvers import tables as solver_tables
from validation.studies.theories import TheoriesSpec, theories_compared
from validation.studies.theories import checks as theory_order_checks

TWO_LINK = load_case(cases_dir() / "two_link_paper.toml")
#: Slopes fitted to exact power laws: what remains is round-off of the errors themselves,
#: formed as f - f_exact (~1e-16 absolute) for errors down to ~1e-9, i.e. 1e-7 relative.
FIT_TOL = 1e-7


def test_fit_slopes_recovers_exact_power_laws_and_skips_floor_and_ceiling():
    n = np.array([2, 4, 8, 16, 32, 64, 128, 256], dtype=float)
    p = np.array([2.0, 4.0, 4.0])
    c = np.array([1.0, 3.0, 30.0])
    err = c * n[:, None] ** -p
    err[-2:, 1] = 1e-14  # a round-off floor, below fit_floor: must be ignored
    slopes = fit_slopes(n, err, floor=1e-11, ceiling=1e-2)
    np.testing.assert_allclose(slopes, -p, atol=FIT_TOL, rtol=0)
    # fewer than three points in the window: no slope
    assert math.isnan(fit_slopes(n[:3], err[:3, :1], floor=1e-11, ceiling=1e-2)[0])


def test_fit_slopes_stops_at_a_round_off_plateau_and_skips_modes_without_a_range():
    n = np.array([2, 4, 8, 16, 32, 64, 128, 256], dtype=float)
    clean = 1e-3 * (n / 2) ** -4.0
    plateau = np.maximum(clean, 1e-9) * np.array([1, 1, 1, 1, 1, 1.7, 0.6, 3.0])
    at_round_off = np.array([3e-9, 1e-9, 4e-9, 2e-9, 1e-9, 5e-9, 2e-9, 1e-9])
    first_order = 1e-3 * (n / 2) ** -1.0
    err = np.column_stack([plateau, at_round_off, first_order])
    slopes = fit_slopes(n, err, floor=1e-11, ceiling=1e-2)
    # the run of falling errors is 2 ... 128 (at 64 the plateau begins, still 9x lower than at
    # 32; at 256 the error rises): the fit is the least-squares line through those seven, and
    # the plateau point costs less than half an order
    expected = np.polyfit(np.log(n[:7]), np.log(plateau[:7]), 1)[0]
    assert slopes[0] == pytest.approx(expected, abs=FIT_TOL)
    assert -4.0 < slopes[0] < -3.5
    assert math.isnan(slopes[1])
    # a slow solver is measured as slow, not excused
    assert slopes[2] == pytest.approx(-1.0, abs=FIT_TOL)


def test_elements_needed_is_the_first_mesh_from_which_on_the_target_holds():
    n = np.array([2, 4, 8, 16])
    err = np.array([[1e-2, 1e-2], [1e-4, 1e-2], [2e-3, 1e-7], [1e-4, 1e-8]])
    # column 0 dips below 1e-3 at 4 but rises again at 8: only from 16 on does it hold
    np.testing.assert_array_equal(elements_needed(n, err, 1e-3), [16.0, 8.0])
    assert np.isnan(elements_needed(n, err, 1e-9)).all()


def test_theories_delta_percent_and_slenderness(closed_form_runner):
    scale = {"timoshenko": 1.0, "euler-bernoulli": 1.02, "inextensible": 1.5}
    run = closed_form_runner(lambda t: scale[t.theory] * np.arange(1.0, t.modes + 1))
    spec = TheoriesSpec(TWO_LINK, thickenings=(1.0, 100.0), postures=((0.0,), (90.0,)), modes=4)
    data = theories_compared(spec, run=run)
    np.testing.assert_allclose(data.delta_percent[..., 1, :], 2.0, rtol=1e-12)
    np.testing.assert_allclose(data.delta_percent[..., 2, :], 50.0, rtol=1e-12)
    np.testing.assert_array_equal(data.delta_percent[..., 0, :], 0.0)
    # the paper's table headers (cases/two_link_paper.toml): L1/h = 833.3 and LT/h = 1733 at
    # thickening 1, 100 times less at 100
    np.testing.assert_allclose(data.slenderness[0], [833.3, 1733.0], rtol=2e-4)
    np.testing.assert_allclose(data.slenderness[1], data.slenderness[0] / 100, rtol=1e-12)
    (t_eb, eb_inext) = theory_order_checks(data)
    assert t_eb.passed and eb_inext.passed
    assert t_eb.value == pytest.approx(1 / 1.02 - 1, rel=1e-12)


def test_theory_order_check_fails_when_timoshenko_is_not_lowest(closed_form_runner):
    scale = {"timoshenko": 1.0, "euler-bernoulli": 1.0 - 1e-6, "inextensible": 1.5}
    run = closed_form_runner(lambda t: scale[t.theory] * np.arange(1.0, t.modes + 1))
    spec = TheoriesSpec(TWO_LINK, thickenings=(1.0,), postures=((45.0,),), modes=3)
    t_eb, _ = theory_order_checks(theories_compared(spec, run=run))
    assert not t_eb.passed
    assert t_eb.value == pytest.approx(1e-6 / (1 - 1e-6), rel=1e-9)


def _fem_off_exudyn_refused(t):
    """Frequencies 1, 2, ... Hz; fem's half its tolerance high, exudyn refusing every task."""
    if t.solver == "exudyn":
        raise RuntimeError("solver exudyn: refused on purpose")
    base = np.arange(1.0, t.modes + 1)
    return base * (1 + 0.5 * FEM_REL_TOL) if t.solver == "fem" else base


def test_solver_check_verdicts_follow_the_tolerance_and_failures(closed_form_runner):
    variants = (make_variant(TWO_LINK, 1.0, (45.0,)),)
    spec = SolversSpec(
        variants=variants,
        candidates=(Candidate("fem", ("timoshenko",)), Candidate("exudyn", ("timoshenko",))),
        modes=5,
    )
    data = solvers_compared(spec, run=closed_form_runner(_fem_off_exudyn_refused))
    fem_f, fem_mac, exu_f, exu_mac = solver_checks(data)
    assert fem_f.passed and fem_mac.passed
    assert fem_f.value == pytest.approx(0.5 * FEM_REL_TOL, rel=1e-6)
    assert fem_mac.value == pytest.approx(1.0, abs=1e-12)
    assert not exu_f.passed and not exu_mac.passed
    assert "refused on purpose" in exu_f.failures[0]

    spec_bad = SolversSpec(variants=variants, candidates=spec.candidates[:1], modes=5)
    bad = closed_form_runner(
        lambda t: np.arange(1.0, 6.0) * (1 + (2 * FEM_REL_TOL if t.solver == "fem" else 0))
    )
    (f_check, _) = solver_checks(solvers_compared(spec_bad, run=bad))
    assert not f_check.passed


def test_solver_tables_give_worst_cases_every_comparison_and_every_pair(closed_form_runner):
    variants = (make_variant(TWO_LINK, 1.0, (45.0,)), make_variant(TWO_LINK, 1.0, (90.0,)))
    spec = SolversSpec(
        variants=variants,
        candidates=(Candidate("fem", ("timoshenko",)), Candidate("exudyn", ("timoshenko",))),
        modes=3,
    )
    summary, cases, modes = solver_tables(
        solvers_compared(spec, run=closed_form_runner(_fem_off_exudyn_refused))
    )
    assert [t.key for t in (summary, cases, modes)] == [
        "solvers_summary",
        "solvers_cases",
        "solvers_modes",
    ]
    fem_row, exu_row = summary.rows
    assert fem_row[:4] == ("fem", "timoshenko", 2, 0)
    # every mode is off by the same factor: the worst is the first variant's first mode
    assert fem_row[4] == pytest.approx(0.5 * FEM_REL_TOL, rel=1e-6)
    assert fem_row[5] == f"{variants[0].label}, mode 1"
    assert fem_row[6] == pytest.approx(1.0, abs=1e-12) and fem_row[8] == 0
    # exudyn failed everywhere: no error, no MAC, no place
    assert exu_row[:4] == ("exudyn", "timoshenko", 2, 2)
    assert math.isnan(exu_row[4]) and math.isnan(exu_row[6])
    assert (exu_row[5], exu_row[7], exu_row[8]) == ("-", "-", 0)
    # one row a comparison (candidate-major, then variant), the failures with their message
    assert [(r[0], r[4]) for r in cases.rows] == [
        (variants[0].label, "fem"),
        (variants[1].label, "fem"),
        (variants[0].label, "exudyn"),
        (variants[1].label, "exudyn"),
    ]
    assert all("refused on purpose" in r[-1] for r in cases.rows[2:])
    # one row a paired mode, of the comparisons that solved: 2 variants x 3 modes of fem
    assert [(r[0], r[2], r[3], r[4]) for r in modes.rows] == [
        (v.label, "fem", k, k) for v in variants for k in (1, 2, 3)
    ]


def test_convergence_slopes_and_elements_needed_from_a_power_law(closed_form_runner):
    # fem error 0.3 (k / n)^4 for mode k, exudyn 0.1 (k / n)^2
    def freqs(t):
        k = np.arange(1.0, t.modes + 1)
        if t.solver == "fem":
            return k**2 * (1 + 0.3 * (k / t.elements) ** 4)
        if t.solver == "exudyn":
            return k**2 * (1 + 0.1 * (k / t.elements) ** 2)
        return k**2

    spec = ConvergenceSpec(
        variants=(make_variant(TWO_LINK, 10.0, (45.0,)),),
        elements=(4, 8, 16, 32, 64, 128),
        modes=3,
        theories=("timoshenko",),
        fit_ceiling=1.0,
    )
    data = convergence(spec, run=closed_form_runner(freqs))
    np.testing.assert_allclose(data.slopes[0, 0, 0], -4.0, atol=FIT_TOL, rtol=0)
    np.testing.assert_allclose(data.slopes[0, 1, 0], -2.0, atol=FIT_TOL, rtol=0)
    # fem mode 3 within 1e-6 needs n >= 3 (0.3e6)^(1/4) = 70.2 -> 128 on this grid
    assert data.needed[0, 0, 0, 1, 2] == 128
    # exudyn mode 1 within 1e-3 needs n >= 10: 16
    assert data.needed[0, 1, 0, 0, 0] == 16
    fem_check, exu_check = convergence_checks(data)
    assert fem_check.passed
    assert fem_check.value == pytest.approx(4.0, abs=FIT_TOL)
    # a second-order "exudyn" falls short of its fourth-order elements' promise
    assert not exu_check.passed
    assert exu_check.value == pytest.approx(2.0, abs=FIT_TOL)


#: exudyn on the paper's two-link arm at 45 deg, Timoshenko, mode 3, at 2 ... 256 elements a
#: link (measured at the commit that added NOISE_MARGIN): the relative error against the exact
#: solver and the rounding noise exudyn states (details["frequency_noise"]); at 2 elements the
#: solve fails (its tenth mode is not resolved): NaN, as in the report.
MEASURED_ELEMENTS = (2, 4, 8, 16, 32, 64, 128, 256)
MEASURED_ERROR = (math.nan, 4.18e-4, 2.68e-5, 1.68e-6, 9.02e-8, 3.91e-8, 4.43e-8, 4.11e-7)
MEASURED_NOISE = (math.nan, 1.27e-9, 3.73e-9, 1.08e-8, 3.08e-8, 8.75e-8, 2.48e-7, 7.03e-7)


def test_convergence_leaves_out_meshes_at_the_rounding_noise_a_solver_states(
    closed_form_runner,
):
    """Past 32 elements exudyn's error is its own rounding (it states it): the step 32 -> 64
    still falls at a local order of 1.2, so a fit blind to the noise took 4 ... 64 and gave
    3.49 for an h^4 element (the default report's one failing check, >= 3.5); within
    NOISE_MARGIN of the stated noise a mesh is left out, and the fit over 4 ... 16 gives 3.98
    (local orders 3.96 and 4.00)."""
    n = np.array(MEASURED_ELEMENTS, dtype=float)
    err = np.array(MEASURED_ERROR)[:, None]
    blind = fit_slopes(n, err, floor=1e-10, ceiling=1e-2)[0]
    assert blind == pytest.approx(-3.49, abs=0.01)
    floor = np.maximum(1e-10, NOISE_MARGIN * np.nan_to_num(MEASURED_NOISE))[:, None]
    aware = fit_slopes(n, err, floor=floor, ceiling=1e-2)[0]
    assert aware == pytest.approx(-3.98, abs=0.01)

    # and through the study: the noise is read from each result's details
    base = closed_form_runner(
        lambda t: (
            np.full(t.modes, 1.0)
            + (MEASURED_ERROR[MEASURED_ELEMENTS.index(t.elements)] if t.elements else 0.0)
        )
    )

    def run(tasks):
        out = base(tasks)
        return [
            dataclasses.replace(
                r,
                details={
                    "frequency_noise": [MEASURED_NOISE[MEASURED_ELEMENTS.index(t.elements)]]
                    * t.modes
                },
            )
            if t.elements and t.solver == "exudyn"
            else r
            for t, r in zip(tasks, out, strict=True)
        ]

    spec = ConvergenceSpec(
        variants=(make_variant(TWO_LINK, 1.0, (45.0,)),),
        elements=MEASURED_ELEMENTS,
        modes=1,
        theories=("timoshenko",),
    )
    data = convergence(spec, run=run)
    # fem states no noise: its fit is the blind one; exudyn's leaves the plateau out
    assert data.slopes[0, 0, 0, 0] == pytest.approx(blind, abs=FIT_TOL)
    assert data.slopes[0, 1, 0, 0] == pytest.approx(aware, abs=FIT_TOL)
    assert rounding_noise(None, 2).tolist() == [0.0, 0.0]  # a failure states none


def test_drop_stiffness_converges_to_the_closed_form(closed_form_runner):
    # f_i(k) = f0_i sqrt(k / (k + k0_i)): dropped by 1 % where k / (k + k0) = 0.99^2
    f0 = np.array([1.0, 4.0, 9.0])
    k0 = np.array([1e4, 2e4, 3e4])

    def freqs(t):
        k = t.manipulator.joints[0].stiffness
        assert t.manipulator.joints[1].stiffness == k  # shoulder and elbow together
        return f0 if k is None else f0 * np.sqrt(k / (k + k0))

    spec = SweepSpec(
        TWO_LINK,
        thickenings=(100.0,),  # EI / (k_max L) = 1.6e-5: the shift k0 / (2 k_max) is within
        postures=((45.0,),),
        points_per_decade=4,
        modes=3,
        refine_iterations=6,
    )
    data = joint_stiffness_sweep(spec, run=closed_form_runner(freqs))
    expected = k0 * 0.99**2 / (1 - 0.99**2)
    np.testing.assert_allclose(data.k_drop[0, 0], expected, rtol=1e-8)
    # the grid alone (no refinement) is only an interpolation
    coarse = joint_stiffness_sweep(
        SweepSpec(**{**spec.__dict__, "refine_iterations": 0}),
        run=closed_form_runner(freqs),
    )
    assert not np.allclose(coarse.k_drop[0, 0], expected, rtol=1e-4)
    np.testing.assert_allclose(coarse.k_drop[0, 0], expected, rtol=0.1)
    assert len(data.k) == 9 * 4 + 1 and data.k[0] == 1e2 and data.k[-1] == 1e11
    fem_c, mono_c, rigid_c = sweep_checks(data)
    assert fem_c.passed and mono_c.passed and rigid_c.passed


def test_drop_outside_the_range_is_reported_as_such(closed_form_runner):
    # mode 1 never drops 1 % in range (k0 tiny); mode 2 has dropped already at k_max
    k0 = np.array([1e-3, 1e13])

    def freqs(t):
        k = t.manipulator.joints[0].stiffness
        f0 = np.array([1.0, 5e6])
        return f0 if k is None else f0 * np.sqrt(k / (k + k0))

    spec = SweepSpec(TWO_LINK, thickenings=(1.0,), postures=((0.0,),), modes=2)
    data = joint_stiffness_sweep(spec, run=closed_form_runner(freqs))
    np.testing.assert_array_equal(data.k_drop[0, 0], [-np.inf, np.inf])
    _, _, rigid_c = sweep_checks(data)
    assert not rigid_c.passed  # mode 2 is far from rigid at k_max


def test_sweep_monotony_check_catches_a_falling_frequency(closed_form_runner):
    def freqs(t):
        k = t.manipulator.joints[0].stiffness
        if k is None:
            return np.array([1.0, 2.0])
        return np.array([1.0 + 1e-6 * math.sin(math.log(k)), 2.0])

    spec = SweepSpec(TWO_LINK, thickenings=(1.0,), postures=((0.0,),), modes=2)
    _, mono, _ = sweep_checks(joint_stiffness_sweep(spec, run=closed_form_runner(freqs)))
    assert not mono.passed
