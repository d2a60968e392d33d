"""Fixtures of the validation tests.

- ``closed_form_runner``: a runner whose "solvers" return frequencies from a closed form the
  test chooses, so that study logic (fits, brackets, refinements, checks) is tested against
  exact answers without depending on a solver's accuracy.
- ``quick_report``: the bundled ``quick`` suite run once with the real solvers (two worker
  processes, as the command line does) and written to a temporary folder; shared by the
  study, report and browser tests.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from flexmodes.model import stations
from flexmodes.results import ModalResult
from validation.runner import Failure, Runner, SolveTask, pool_runner


def _shapes(n_modes: int, n_points: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.standard_normal((2 * n_points, n_modes)))
    return q.T.reshape(n_modes, n_points, 2)


@pytest.fixture
def closed_form_runner() -> Callable[[Callable[[SolveTask], np.ndarray]], Runner]:
    """Factory: ``make(frequencies)`` -> a runner returning ``frequencies(task)`` (Hz).

    ``frequencies`` may raise to make a task fail; mode shapes are one fixed orthonormal set,
    the same for every solver, so every pairing is the identity.
    """

    def make(frequencies: Callable[[SolveTask], np.ndarray]) -> Runner:
        def run(tasks):
            out = []
            for t in tasks:
                try:
                    f = np.asarray(frequencies(t), dtype=float)
                except Exception as exc:
                    out.append(Failure(t, "solver", str(exc)))
                    continue
                st = stations(t.manipulator)
                out.append(
                    ModalResult(
                        case=t.manipulator.name,
                        solver=t.solver,
                        theory=t.theory,
                        angles_deg=t.manipulator.angles_deg,
                        frequencies_hz=f,
                        points=st.points,
                        link=st.link,
                        shapes=_shapes(len(f), len(st.points)),
                    )
                )
            return out

        return run

    return make


@pytest.fixture(scope="session")
def quick_data():
    """The ``quick`` suite's data, computed once with the real solvers on two workers."""
    from validation.suite import load_suite, run_suite

    with pool_runner(jobs=2) as run:
        return run_suite(load_suite("quick"), run=run)


@pytest.fixture(scope="session")
def quick_report(quick_data, tmp_path_factory):
    """(report, folder): the quick suite's report written once."""
    from validation.report import build_report, write_report

    report = build_report(quick_data, jobs=2, dpi=60)
    folder = write_report(report, tmp_path_factory.mktemp("report") / "latest")
    return report, folder
