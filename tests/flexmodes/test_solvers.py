"""The solver registry's classes of failure (flexmodes.solvers.solve): an option out of
range or an impossible request is an OptionError (exit 2 on the command line); a solver that
cannot deliver, including a model it cannot factor, a SolverError (exit 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import analytic
from flexmodes.cases import load_case
from flexmodes.errors import CaseError, OptionError, SolverError
from flexmodes.solvers import solve

ROOT = Path(__file__).resolve().parents[2]
THREE = load_case(ROOT / "cases" / "three_link_industrial.toml")

OPTIONS = [
    ({"solver": "ansys"}, "solver", "one of analytic, fem, exudyn"),
    ({"theory": "rayleigh"}, "theory", "one of timoshenko, euler-bernoulli, inextensible"),
    ({"modes": 0}, "modes", "an integer >= 1"),
    ({"modes": 2.5}, "modes", "an integer >= 1"),
    ({"modes": True}, "modes", "an integer >= 1"),
    ({"method": "paper", "solver": "fem"}, "method", "only with the analytic solver"),
    ({"method": "bisection"}, "method", "one of dynamic-stiffness, paper"),
    ({"elements": 8}, "elements", "only with the fem or exudyn solver"),
    ({"elements": 0, "solver": "fem"}, "elements", "an integer >= 1 (elements per link)"),
]


@pytest.mark.parametrize(("kwargs", "option", "allowed"), OPTIONS, ids=[str(o[0]) for o in OPTIONS])
def test_options_out_of_range_are_option_errors(kwargs: dict, option: str, allowed: str) -> None:
    with pytest.raises(OptionError) as info:
        solve(THREE, **kwargs)
    err = info.value
    assert err.option == option and err.allowed == allowed
    assert str(err) == f"options: {option}: found {kwargs[option]!r}; allowed: {allowed}"
    flag = "--" + option
    assert err.command_line_text() == (
        f"<command line>: {flag}: found {kwargs[option]!r}; allowed: {allowed}"
    )


def _raising(exc: BaseException):
    def solver(*args, **kwargs):
        raise exc

    return solver


@pytest.mark.parametrize(
    ("exc", "text"),
    [
        # the case: a model of moduli 1e-300 / 1e300 that blamed the command line
        (
            ValueError("dynamic stiffness has no diagonal at DOFs [3]"),
            "cannot solve this model: dynamic stiffness has no diagonal at DOFs [3]",
        ),
        (
            np.linalg.LinAlgError("Singular matrix"),
            "numerical breakdown on this model: Singular matrix",
        ),
        (
            OverflowError(34, "Numerical result out of range"),
            "cannot solve this model: OverflowError: (34, 'Numerical result out of range')",
        ),
        (FloatingPointError("overflow"), "cannot solve this model: FloatingPointError: overflow"),
    ],
    ids=["ValueError", "LinAlgError", "OverflowError", "FloatingPointError"],
)
def test_a_model_the_solver_cannot_factor_is_a_solver_failure(monkeypatch, exc, text) -> None:
    monkeypatch.setattr(analytic, "solve", _raising(exc))
    with pytest.raises(SolverError) as info:
        solve(THREE, modes=2)
    assert info.value.solver == "analytic"
    assert str(info.value) == f"solver analytic: {text}"
    assert info.value.__cause__ is exc


@pytest.mark.parametrize(
    "exc",
    [
        OptionError("modes", "40", "at most 21, the degrees of freedom of the mesh"),
        CaseError("arm.toml", "links[0]", "x", "y"),
        SolverError("analytic", "did not converge", mode=3),
    ],
    ids=["OptionError", "CaseError", "SolverError"],
)
def test_the_solvers_own_classes_pass_unchanged(monkeypatch, exc) -> None:
    monkeypatch.setattr(analytic, "solve", _raising(exc))
    with pytest.raises(type(exc)) as info:
        solve(THREE, modes=2)
    assert info.value is exc


def test_extreme_moduli_solve_without_runtime_warnings() -> None:
    """E = 1e300 Pa (accepted, and warned about as implausible by the case reader): the exact
    solver works in the arm's own units (analytic.units), so nothing overflows and no
    RuntimeWarning escapes; every stiffness scales with E (G from E and nu), so the
    frequencies are those at the arm's own E times sqrt(1e300 / E)."""
    import dataclasses
    import warnings

    link = THREE.links[0]
    material = dataclasses.replace(link.material, youngs_modulus=1e300)
    arm = dataclasses.replace(
        THREE, links=tuple(dataclasses.replace(k, material=material) for k in THREE.links)
    )
    assert all(k.material == link.material for k in THREE.links)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        huge = solve(arm, modes=3)
    plain = solve(THREE, modes=3)
    scale = np.sqrt(1e300 / link.material.youngs_modulus)
    # (both roots refined to the default rtol 1e-12)
    np.testing.assert_allclose(huge.frequencies_hz, plain.frequencies_hz * scale, rtol=1e-10)
