"""The public face of fem: what solve returns, and how bad arguments and failures are told."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import fem
from flexmodes.cases import load_case
from flexmodes.errors import AccuracyWarning, OptionError, SolverError
from flexmodes.model import STATIONS_PER_LINK
from flexmodes.solvers import solve as dispatch

CASES = Path(__file__).resolve().parents[2] / "cases"


@pytest.fixture(scope="module")
def arm():
    return load_case(CASES / "three_link_industrial.toml")


def test_solve_returns_the_common_result(arm):
    res = fem.solve(arm, theory="timoshenko", modes=7, elements=16)
    assert res.solver == "fem" and res.theory == "timoshenko"
    assert res.frequencies_hz.shape == (7,)
    assert np.all(np.diff(res.frequencies_hz) > 0)
    assert res.shapes.shape == (7, arm.n_links * STATIONS_PER_LINK, 2)
    assert res.axial_energy_fraction.shape == (7,)
    assert np.all((res.axial_energy_fraction >= 0) & (res.axial_energy_fraction <= 1))
    d = res.details
    assert d["elements_per_link"] == [16, 16, 16] and d["mesh"] == "explicit"
    assert d["n_dof"] == fem.assemble(arm, theory="timoshenko", elements=16).n_dof
    assert d["eigen_path"] in ("dense", "sparse")
    assert d["shift"] == 0.0
    assert len(d["residuals"]) == 7 and max(d["residuals"]) < 1e-6
    json.dumps(res.to_dict(include_shapes=True))  # JSON-able throughout
    assert res.elapsed_s > 0


def test_default_mesh_is_used(arm):
    res = fem.solve(arm, modes=2)
    expected = fem.default_mesh(arm, theory="timoshenko", modes=2, rtol=fem.PROMISED_RTOL)
    assert res.details["mesh"] == "default"
    assert res.details["elements_per_link"] == list(expected)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_the_harness_dispatch_reaches_fem(arm, theory):
    res = dispatch(arm, solver="fem", theory=theory, modes=3, elements=8)
    direct = fem.solve(arm, theory=theory, modes=3, elements=8)
    assert res.solver == "fem"
    assert np.array_equal(res.frequencies_hz, direct.frequencies_hz)


@pytest.mark.parametrize("elements", [0, -3, 2.5, True, "8"])
def test_bad_elements_are_refused(arm, elements):
    with pytest.raises(ValueError, match="elements"):
        fem.solve(arm, elements=elements)


@pytest.mark.parametrize("modes", [0, -1, 1.5, False])
def test_bad_modes_are_refused(arm, modes):
    with pytest.raises(ValueError, match="modes"):
        fem.solve(arm, modes=modes, elements=4)


def test_more_modes_than_the_model_has_are_refused(arm):
    """All N modes of the model are computed (fem.eigen); fem.solve refuses N + 1 as an
    impossible request, and warns on N: the top of the spectrum of one element a link is
    159 % off (mode 10 here), a mode the mesh cannot represent."""
    model = fem.assemble(arm, theory="euler-bernoulli", elements=1)
    n = model.n_dof
    assert len(fem.eigen(model, modes=n).eigenvalues) == n
    with pytest.raises(OptionError, match=f"found {n + 1}; allowed: at most {n}, the degrees"):
        fem.solve(arm, theory="euler-bernoulli", modes=n + 1, elements=1)
    with pytest.warns(AccuracyWarning, match="cannot represent"):
        fem.solve(arm, theory="euler-bernoulli", modes=n, elements=1)


def test_unknown_theory_and_axial_field_are_refused(arm):
    with pytest.raises(ValueError, match="theory"):
        fem.solve(arm, theory="bernoulli", elements=4)
    with pytest.raises(ValueError, match="axial"):
        fem.assemble(arm, theory="timoshenko", elements=4, axial="cubic")
    with pytest.raises(ValueError, match="path"):
        fem.eigen(fem.assemble(arm, elements=4), modes=2, path="lanczos")


def test_eigsh_failure_is_a_solver_error(arm, monkeypatch):
    """ARPACK not converging (simulated: shift-invert converges here in one restart) becomes a
    SolverError naming the first mode that did not converge."""
    import fem.spectrum as eigen_module

    def no_convergence(*args, **kwargs):
        raise spla.ArpackNoConvergence("simulated", np.ones(3), np.ones((5, 3)))

    monkeypatch.setattr(eigen_module.spla, "eigsh", no_convergence)
    model = fem.assemble(arm, theory="timoshenko", elements=64)
    with pytest.raises(SolverError) as info:
        fem.eigen(model, modes=10, path="sparse")
    assert info.value.solver == "fem"
    assert info.value.mode == 4
    assert "eigsh" in str(info.value) and "3 of 10" in str(info.value)


def test_single_element_links_work(arm):
    for theory in ("timoshenko", "euler-bernoulli", "inextensible"):
        res = fem.solve(arm, theory=theory, modes=3, elements=1)
        assert np.all(res.frequencies_hz > 0)
