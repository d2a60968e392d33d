"""The quick suite with the real solvers: every study runs and every cross-check passes.

The tolerances are those of :mod:`validation.checks` (each with its reason there); this is
the reduced grid of the default report, so a pass here is the same verdict on fewer cases.
"""

from __future__ import annotations

import numpy as np

from validation.report import suite_checks


def test_every_study_ran_without_a_failed_solve(quick_data):
    assert [s for s in quick_data.suite.studies() if getattr(quick_data, s) is None] == []
    assert [f.describe() for f in quick_data.failures()] == []


def test_every_cross_check_of_the_quick_suite_passes(quick_data):
    checks = suite_checks(quick_data)
    assert len(checks) >= 10
    failed = [
        f"{c.name}: {c.value:.3g} (tol {c.tolerance:g}) at {c.worst_case}"
        for c in checks
        if not c.passed
    ]
    assert failed == []


def test_timoshenko_and_euler_bernoulli_part_as_the_links_thicken(quick_data):
    # the paper's finding: differences grow with thickness (here x1 against x100);
    # the bending correction scales like (h / L)^2, so by far more than a factor 100
    d = quick_data.theories
    ieb = d.spec.theories.index("euler-bernoulli")
    thin = np.abs(d.delta_percent[0, :, ieb, :2]).max()
    thick = np.abs(d.delta_percent[-1, :, ieb, :2]).max()
    assert thick > 100 * thin
