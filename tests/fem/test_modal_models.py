"""fem and exudyn modal data, internal forces and frequency responses against the exact ones.

The exact references are the dynamic-stiffness modes and receptances (analytic), checked
against closed forms in tests/analytic/test_modal_closed_forms.py. Tolerances:

- fem at 48 elements a link: its frequencies, shapes and equilibrium-recovered forces
  converge as h^4 (tests/fem/test_convergence.py); measured on the three-link arm below
  frequencies 1.6e-8, modal masses 7e-8, N T M at roots and mid-spans 6e-8 of each mode's
  largest: FEM_RTOL = 1e-6 leaves a factor of 15.
- exudyn at 24 elements a link: frequencies and modal masses converge as h^4 (measured 8e-7,
  7e-6); its internal forces come from the elements' constitutive outputs, E I kappa with the
  quadratic beam's curvature linear in each element, so they converge as h^2 only: measured
  M 1.9e-3, N 4e-5, T 2.3e-2 of each mode's largest, and the M error falls by 3.96 (slope 2)
  from 24 to 48 elements. Tolerances: EXUDYN_MASS_RTOL 5e-5, EXUDYN_M_RTOL 5e-3,
  EXUDYN_N_RTOL 2e-4, EXUDYN_T_RTOL 5e-2, and the fitted slope of M within 2 +- 0.3.
- modal superposition with 12 modes and the static correction, three frequencies between
  0.37 and 2.6 omega_1: the truncation left is the truncated modes' dynamic share, measured
  3.7e-5 of each pair's largest response for all three solvers (analytic modes too), so
  SUPERPOSITION_RTOL = 2e-4; without the correction the error is 0.35 (a strain near a
  joint), so the correction is checked to gain at least a factor 100.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexmodes import load_case
from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
)
from flexmodes.modal import exact_frequency_response, modal_data, modal_model
from flexmodes.statespace import state_space

CASES = Path(__file__).resolve().parents[2] / "cases"
FEM_RTOL = 1e-6
EXUDYN_MASS_RTOL = 5e-5
EXUDYN_M_RTOL = 5e-3
EXUDYN_N_RTOL = 2e-4
EXUDYN_T_RTOL = 5e-2
SUPERPOSITION_RTOL = 2e-4
MODES = 6
INPUTS = (JointTorque(2), PointForce(4, "y"), BaseRotation())
OUTPUTS = (
    JointAngle(2),
    PointMotion(4, "x"),
    PointMotion(4, "y", "acceleration"),
    Strain(1),
    Strain(2, 0.6),
)


@pytest.fixture(scope="module")
def arm():
    return (
        load_case(CASES / "three_link_industrial.toml")
        .with_angles([45.0, 90.0])
        .with_joint_stiffness(2, 2e5)
    )


@pytest.fixture(scope="module")
def exact(arm):
    return modal_data(arm, solver="analytic", modes=MODES)


def _force_errors(a, b, name: str) -> tuple[float, float]:
    """Largest error at the link roots and mid-spans, relative to each mode's largest."""
    ref, got = getattr(a, name), getattr(b, name)
    scale = np.abs(ref).max(axis=(1, 2))[:, None]
    root = np.nanmax(np.abs(got[:, :, 0] - ref[:, :, 0]) / scale)
    mid = np.nanmax(np.abs(got[:, :, 10] - ref[:, :, 10]) / scale)
    return float(root), float(mid)


def test_fem_modes_and_forces(arm, exact) -> None:
    fem = modal_data(arm, solver="fem", modes=MODES, elements=48)
    np.testing.assert_allclose(fem.omega, exact.omega, rtol=FEM_RTOL)
    np.testing.assert_allclose(fem.modal_mass, exact.modal_mass, rtol=FEM_RTOL)
    np.testing.assert_allclose(fem.participation, exact.participation, rtol=FEM_RTOL)
    np.testing.assert_allclose(fem.rigid_inertia, exact.rigid_inertia, rtol=1e-12)
    jr = np.abs(exact.joint_rotation).max()
    np.testing.assert_allclose(fem.joint_rotation, exact.joint_rotation, atol=FEM_RTOL * jr)
    for name in ("axial_force", "shear_force", "bending_moment"):
        root, mid = _force_errors(exact, fem, name)
        assert root < FEM_RTOL and mid < FEM_RTOL, (name, root, mid)
    # the same sign convention: shapes correlate positively
    assert np.all(np.einsum("mpk,mpk->m", fem.global_displacement, exact.global_displacement) > 0)


def test_exudyn_modes_and_forces(arm, exact) -> None:
    errors = {}
    for ne in (24, 48):
        ex = modal_data(arm, solver="exudyn", modes=MODES, elements=ne)
        errors[ne] = {n: _force_errors(exact, ex, n) for n in ("axial_force", "bending_moment")}
        if ne == 24:
            np.testing.assert_allclose(ex.modal_mass, exact.modal_mass, rtol=EXUDYN_MASS_RTOL)
            np.testing.assert_allclose(ex.participation, exact.participation, rtol=EXUDYN_MASS_RTOL)
            assert max(errors[24]["bending_moment"]) < EXUDYN_M_RTOL
            assert max(errors[24]["axial_force"]) < EXUDYN_N_RTOL
            assert max(_force_errors(exact, ex, "shear_force")) < EXUDYN_T_RTOL
    slope = math.log(max(errors[24]["bending_moment"]) / max(errors[48]["bending_moment"])) / (
        math.log(2.0)
    )
    assert abs(slope - 2.0) < 0.3, slope


@pytest.fixture(scope="module")
def grid_and_exact(arm, exact):
    w = exact.omega[0] * np.array([0.37, 1.5, 2.6])
    return w, exact_frequency_response(arm, inputs=INPUTS, outputs=OUTPUTS, omega=w).H


@pytest.mark.parametrize(
    ("solver", "elements"),
    [("analytic", None), ("fem", 48), ("exudyn", 24)],
)
def test_superposition_meets_exact_receptance(arm, grid_and_exact, solver, elements) -> None:
    w, h_exact = grid_and_exact
    scale = np.abs(h_exact).max(axis=0, keepdims=True)
    errs = {}
    for sc in (False, True):
        mm = modal_model(
            arm,
            solver=solver,
            modes=12,
            inputs=INPUTS,
            outputs=OUTPUTS,
            static_correction=sc,
            elements=elements,
        )
        errs[sc] = float((np.abs(mm.frequency_response(w).H - h_exact) / scale).max())
    assert errs[True] < SUPERPOSITION_RTOL, errs
    assert errs[False] > 100 * errs[True], errs


def test_state_space_equals_superposition(arm) -> None:
    """(A, B, C, D) reproduces the modal sum to rounding: with the static correction for
    displacement-type outputs, and (without it) for accelerations."""
    outs_disp = (JointAngle(2), PointMotion(4, "x"), Strain(1))
    mm = modal_model(
        arm, modes=8, inputs=INPUTS, outputs=outs_disp, damping=0.02, static_correction=True
    )
    ss = state_space(mm)
    w = mm.omega[0] * np.array([0.2, 1.0, 3.3])
    a, b = mm.frequency_response(w).H, ss.frequency_response(w).H
    np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-14 * np.abs(a).max())
    acc = (PointMotion(4, "y", "acceleration"),)
    mm = modal_model(arm, modes=8, inputs=INPUTS, outputs=acc, damping=0.02)
    a, b = mm.frequency_response(w).H, state_space(mm).frequency_response(w).H
    np.testing.assert_allclose(b, a, rtol=1e-10)
    assert ss.A.shape == (16, 16) and ss.B.shape == (16, 3) and ss.C.shape == (3, 16)


def test_state_space_to_control(arm) -> None:
    control = pytest.importorskip("control")
    mm = modal_model(arm, modes=4, inputs=(JointTorque(2),), outputs=(JointAngle(2),), damping=0.01)
    ss = state_space(mm)
    sys = ss.to_control()
    assert isinstance(sys, control.StateSpace)
    w = np.array([3.0, 30.0])
    mag = np.abs(np.array([sys(1j * v) for v in w]).reshape(-1))
    np.testing.assert_allclose(mag, np.abs(ss.frequency_response(w).H[:, 0, 0]), rtol=1e-12)
    assert list(sys.input_labels) == ["torque:2"] and list(sys.output_labels) == ["angle:2"]


def test_exudyn_torque_pulse_peaks_at_exact_frequencies() -> None:
    """A small half-sine torque pulse across the elbow of the exudyn model (4 elements a
    link, trapezoidal rule, 4 s): the periodogram's peaks lie within the frequency resolution
    1 / duration = 0.25 Hz of the exact frequencies of the first three modes (the coarse
    mesh's own frequency error is below 1e-3 of them; the rule's period error
    (omega dt)^2 / 12 below 2e-3 at 43 Hz)."""
    import analytic
    from fem.exudyn_model import torque_pulse_response

    arm = (
        load_case(CASES / "three_link_industrial.toml")
        .with_angles([45.0, 90.0])
        .with_joint_stiffness(2, 2e5)
        .with_joint_stiffness(3, 5e5)
    )
    f = analytic.solve(arm, modes=3).frequencies_hz
    r = torque_pulse_response(
        arm,
        joint=2,
        output=PointMotion(4, "y"),
        elements=4,
        duration=4.0,
        step=5e-4,
        pulse_width=2e-3,
        amplitude=50.0,
    )
    assert r.resolution_hz == pytest.approx(0.25)
    nearest = np.array([r.peaks_hz[np.argmin(np.abs(r.peaks_hz - fk))] for fk in f])
    assert np.all(np.abs(nearest - f) <= r.resolution_hz), (nearest, f)
    # linear range: the tip moves by micrometres
    assert np.abs(r.output).max() < 1e-4
