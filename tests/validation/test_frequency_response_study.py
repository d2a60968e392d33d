"""The report's frequency-response study: the modal superpositions of fem and exudyn against
the exact receptance under the truncation bound, the collocated pair's interlacing, exudyn's
pulse spectrum against the exact frequencies, and the study table's refusals.

The truncation bound (validation/studies/frequency_response.py and docs/MODAL_MODELS.md): for
a collocated pair the modes left out by an N-mode superposition with a static correction R
leave at most q^2 / (1 - q^2) |R| below q omega_{N+1}; the check's tolerance is twice that
plus 1e-5 for the mesh.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexmodes import load_case
from flexmodes.channels import JointTorque, PointForce
from flexmodes.errors import CaseError
from validation.bundled import case_path
from validation.studies import ParseContext
from validation.studies import frequency_response as frf
from validation.studies.base import StudyReader


@pytest.fixture(scope="module")
def rigid_arm():
    return load_case(case_path("three_link_industrial"))


@pytest.mark.parametrize("modes", [1, 4])
def test_the_truncation_bound_holds_and_is_not_only_the_mesh_term(rigid_arm, modes) -> None:
    """One mode: the truncation term of the tolerance dominates its mesh term, and the
    measured error is within it (measured 1.58e-3 against a bound of 1.59e-3 before the
    safety factor: one mode left out dominates, so the bound is nearly attained)."""
    spec = frf.FrfSpec(
        base=rigid_arm, posture=rigid_arm.angles_deg[1:], modes=modes, time_domain=False
    )
    data = frf.frequency_responses(spec)
    assert isinstance(data.input, PointForce)  # every joint rigid: a tip force
    assert not data.failures
    for solver in ("fem", "exudyn"):
        value, _, tol = data.truncation[solver]
        assert value <= tol, (solver, value, tol)
        if modes == 1:
            assert tol > 100 * frf.MESH_TERM, (solver, tol)  # the bound is what is tested
    assert all(c.passed for c in frf.checks(data))


def test_a_superposition_without_its_static_correction_fails_the_check(
    rigid_arm, monkeypatch
) -> None:
    """The check can fail: dropping the static correction leaves the quasi-static share of
    the modes left out (5.5e-5 of the response with 6 modes, measured) above the bound."""
    real = frf.modal_model

    def uncorrected(*args, **kwargs):
        kwargs["static_correction"] = False
        model = real(*args, **kwargs)
        return model if model.residual is not None else _with_residual(model, real, args, kwargs)

    def _with_residual(model, real, args, kwargs):
        # keep the residual for the bound, drop it from the response
        corrected = real(*args, **{**kwargs, "static_correction": True})
        return _Uncorrected(model, corrected.residual)

    monkeypatch.setattr(frf, "modal_model", uncorrected)
    spec = frf.FrfSpec(base=rigid_arm, posture=rigid_arm.angles_deg[1:], modes=6, solvers=("fem",))
    data = frf.frequency_responses(spec)
    check = next(c for c in frf.checks(data) if c.name.startswith("fem"))
    assert not check.passed, (check.value, check.tolerance)


class _Uncorrected:
    """A modal model that reports a residual but does not add it to its response."""

    def __init__(self, model, residual) -> None:
        self._model, self.residual = model, residual

    def frequency_response(self, omega):
        return self._model.frequency_response(omega)


@pytest.mark.slow
def test_an_elastic_elbow_gets_interlacing_and_the_pulse_spectrum(rigid_arm) -> None:
    """Elbow and wrist elastic, straight-free posture for the time domain: four curves, the
    poles and antiresonances interlace, and the pulse's peaks lie within its resolution."""
    base = rigid_arm.with_joint_stiffness(2, 2e5).with_joint_stiffness(3, 5e5)
    spec = frf.FrfSpec(base=base, posture=(45.0, 90.0), modes=6)
    data = frf.frequency_responses(spec)
    assert data.input == JointTorque(2)
    assert [c.response.method for c in data.curves][-1] == "time domain"
    assert len(data.curves) == 4
    checks = {c.name: c for c in frf.checks(data)}
    assert len(checks) == 4 and all(c.passed for c in checks.values()), checks
    pulse = next(c for n, c in checks.items() if "time-domain" in n)
    assert pulse.tolerance == pytest.approx(data.pulse_resolution_hz)
    # the antiresonances are those of the arm with the elbow locked
    assert np.all(data.zeros_hz[:3] > data.poles_hz[:3])
    assert np.all(data.zeros_hz[:3] < data.poles_hz[1:4])


def test_interlacing_violations_are_counted() -> None:
    poles = np.array([0.0, 2.0, 5.0, 9.0])
    assert frf._interlace_violations(poles, np.array([1.0, 3.0, 6.0]))[0] == 0
    bad, first = frf._interlace_violations(poles, np.array([1.0, 6.0, 7.0]))
    assert bad == 1 and "antiresonance 2" in first


def test_a_kinked_rigid_joint_says_why_there_is_no_time_domain(rigid_arm) -> None:
    base = rigid_arm.with_joint_stiffness(2, 2e5)  # joint 3 rigid at 45 degrees
    spec = frf.FrfSpec(base=base, posture=(45.0, 90.0), modes=3, solvers=("fem",))
    data = frf.frequency_responses(spec)
    assert any("not run" in n and "rigid joint" in n for n in data.notes), data.notes
    assert [c.response.method for c in data.curves][-1] != "time domain"


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"posture": [45]}, "frequency_response.posture"),
        ({"modes": 1}, "frequency_response.modes"),
        ({"solvers": ["analytic"]}, "frequency_response.solvers"),
        ({"theory": "rigid"}, "frequency_response.theory"),
        ({"time_domain": "yes"}, "frequency_response.time_domain"),
    ],
)
def test_bad_tables_are_refused_with_the_key(tmp_path, table, key) -> None:
    reader = StudyReader("bad.toml", tmp_path)
    t = {"case": "three_link_industrial.toml", **table}
    with pytest.raises(CaseError) as info:
        frf.parse(reader, t, ParseContext(modes=6, specs={}))
    assert key in str(info.value) and "bad.toml" in str(info.value)
