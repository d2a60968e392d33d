"""Complete exact modes and exact receptances against closed forms and structural theorems.

References written out here:

- Euler-Bernoulli cantilever modes phi = cosh ax - cos ax - s (sinh ax - sin ax), a = b / L,
  s = (sinh b - sin b) / (cosh b + cos b), 1 + cos b cosh b = 0: int_0^L phi^2 dx = L and
  |phi(L)| = 2 (Blevins, Formulas for Natural Frequency and Mode Shape, Table 8-1 and
  Bishop and Johnson, The Mechanics of Vibration, 1960, sec. 7.3), so with the mode scaled
  to a unit tip deflection the modal mass is m / 4 (m = rho S L) for every mode; the mass-
  normalised root moment is E I phi''(0) / sqrt(m) = 2 E I a^2 / sqrt(m), the root shear
  -E I phi'''(0) / sqrt(m) = 2 s E I a^3 / sqrt(m). Base rotation: int_0^L x phi dx =
  phi''(0) / a^4 = 2 L^2 / b^2 (integrate E I phi'''' = omega^2 rho S phi by parts against x,
  free end phi''(L) = phi'''(L) = 0), so the effective inertia is 4 m L^2 / b^4.
- Cantilever receptances from its closed-form dynamic stiffness (Bishop and Johnson, Table
  of receptances of a clamped-free beam): tip force to tip deflection
  (sin b cosh b - cos b sinh b) / (E I a^3 (1 + cos b cosh b)), tip moment to tip rotation
  (sin b cosh b + cos b sinh b) / (E I a (1 + cos b cosh b)), cross term
  sin b sinh b / (E I a^2 (1 + cos b cosh b)), b = L (omega^2 rho S / E I)^(1/4), complex
  with the modulus E (1 + i eta); axial tip receptance tan(kappa) / (E S kappa / L),
  kappa = omega L / c.
- The tip deflection of a cantilever under the inertia load of a base angular acceleration
  alpha, q(x) = -rho S alpha x, quasi-statically: -11 rho S alpha L^5 / (120 E I) (the
  triangular load q0 x / L gives 11 q0 L^4 / (120 E I): Roark's Formulas for Stress and
  Strain, 7th ed., Table 8.1 case 2e).
- Antiresonances: the zeros of a collocated driving-point receptance (torque across a joint,
  that joint's angle) are the natural frequencies of the arm with that joint locked (the
  minor of K(omega) without the joint's DOF), and they interlace with the poles (Rayleigh's
  theorem of one added constraint).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from arm_strategies import arms
from hypothesis import HealthCheck, given, settings
from scipy.optimize import brentq

import analytic
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case
from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
)
from flexmodes.modal import exact_frequency_response, modal_data, modal_model

CASES = Path(__file__).resolve().parents[2] / "cases"

#: Closed forms evaluated here to ~1e-15 against fields integrated by a Gauss rule exact to
#: rounding and roots refined to ~1e-14: the issue asks for 1e-10.
CLOSED_FORM_RTOL = 1e-10
#: Receptance against the closed form: K(omega) is solved at a frequency away from its poles;
#: measured 3e-13 at most on the grid below, 1e-10 leaves room for the conditioning near them.
RECEPTANCE_RTOL = 1e-10
#: A quasi-static response at omega = 1e-4 omega_1 differs from the static one by about
#: (omega / omega_1)^2 = 1e-8.
QUASI_STATIC_RTOL = 1e-7
#: The two assemblies of the exact receptance (damped nodal, undamped deformation coordinates)
#: at eta = 1e-10: measured 7e-10 relative on the three-link arm, every pair.
PATHS_RTOL = 1e-8
#: The cantilever roots of shared reference tables, 11 significant digits.
BETA = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910])
QUOTED_RTOL = 1e-9

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)


def _beta(count: int) -> np.ndarray:
    f = lambda b: math.cos(b) + 1.0 / math.cosh(b)  # noqa: E731  (1 + cos b cosh b) / cosh b
    grid = np.linspace(0.5, (count + 1) * math.pi, 40 * count)
    y = np.array([f(v) for v in grid])
    idx = np.flatnonzero(np.sign(y[1:]) != np.sign(y[:-1]))
    return np.array([brentq(f, grid[i], grid[i + 1], xtol=1e-300, rtol=1e-15) for i in idx])[:count]


@pytest.fixture(scope="module")
def cantilever() -> Manipulator:
    return load_case(CASES / "cantilever_slender.toml")


@pytest.fixture(scope="module")
def cantilever_modes(cantilever):
    return modal_data(cantilever, solver="analytic", theory="euler-bernoulli", modes=8)


def _bending(md):
    """Modes whose fields are bending (V), not axial (U)."""
    return np.abs(md.v).max(axis=(1, 2)) > np.abs(md.u).max(axis=(1, 2))


def test_cantilever_modal_masses_and_root_forces(cantilever, cantilever_modes) -> None:
    md = cantilever_modes
    link = cantilever.links[0]
    m, L, EI = link.rhoS * link.length, link.length, link.EI
    bend = _bending(md)
    beta = _beta(int(bend.sum()))
    np.testing.assert_allclose(beta[:5], BETA, rtol=QUOTED_RTOL)
    a = beta / L
    s = (np.sinh(beta) - np.sin(beta)) / (np.cosh(beta) + np.cos(beta))
    np.testing.assert_allclose(md.modal_mass[bend], m / 4, rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(
        md.modal_stiffness[bend], md.omega[bend] ** 2 * m / 4, rtol=CLOSED_FORM_RTOL
    )
    root_moment = np.abs(md.bending_moment[bend, 0, 0])
    np.testing.assert_allclose(root_moment, 2 * EI * a**2 / math.sqrt(m), rtol=CLOSED_FORM_RTOL)
    root_shear = np.abs(md.shear_force[bend, 0, 0])
    np.testing.assert_allclose(root_shear, 2 * s * EI * a**3 / math.sqrt(m), rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(np.abs(md.v[bend, 0, -1]), 2 / math.sqrt(m), rtol=CLOSED_FORM_RTOL)
    # the root strain of the top fibre is -h/2 M / (E I)
    eps = md.strain()[bend, 0, 0]
    np.testing.assert_allclose(
        eps, -md.half_depth[0] * md.bending_moment[bend, 0, 0] / EI, rtol=1e-15
    )
    # the clamp: no slope at the root (to the rounding of the fields)
    assert np.all(np.abs(md.psi[bend, 0, 0]) < 1e-12 * np.abs(md.psi[bend]).max(axis=(1, 2)))


def test_cantilever_effective_inertia(cantilever, cantilever_modes) -> None:
    md = cantilever_modes
    link = cantilever.links[0]
    m, L = link.rhoS * link.length, link.length
    bend = _bending(md)
    beta = _beta(int(bend.sum()))
    np.testing.assert_allclose(
        md.effective_inertia[bend], 4 * m * L**2 / beta**4, rtol=CLOSED_FORM_RTOL
    )
    # an axial mode of a straight cantilever does not take part in a base rotation
    assert np.all(np.abs(md.participation[~bend]) < 1e-12 * np.abs(md.participation).max())
    np.testing.assert_allclose(md.rigid_inertia, m * L**2 / 3, rtol=1e-14)
    assert md.effective_inertia.sum() < md.rigid_inertia


def test_mass_normalised_and_signed(cantilever_modes) -> None:
    """phi^T M phi = 1 is the normalisation; the virial theorem (strain energy = omega^2
    times it) holds to rounding; the sign convention is that of ModalResult shapes."""
    md = cantilever_modes
    assert max(md.details["energy_balance"]) < CLOSED_FORM_RTOL
    g = md.global_displacement.reshape(md.n_modes, -1)
    big = g[np.arange(md.n_modes), np.abs(g).argmax(axis=1)]
    assert np.all(big > 0)


@pytest.mark.parametrize("eta", [0.0, 0.02])
def test_cantilever_receptance(cantilever, eta: float) -> None:
    link = cantilever.links[0]
    L, rhoS = link.length, link.rhoS
    EI, ES = link.EI * (1 + 1j * eta), link.ES * (1 + 1j * eta)
    w = np.linspace(1.0, 3000.0, 41)  # through the first three bending modes
    tip_y, tip_x = PointForce(2, "y"), PointForce(2, "x")
    outs = (PointMotion(2, "y"), PointMotion(2, "x"))
    fr = exact_frequency_response(
        cantilever,
        theory="euler-bernoulli",
        inputs=(tip_y, tip_x),
        outputs=outs,
        omega=w,
        loss_factor=eta,
    )
    b = L * (w**2 * rhoS / EI) ** 0.25
    a = b / L
    den = 1 + np.cos(b) * np.cosh(b)
    h_vf = (np.sin(b) * np.cosh(b) - np.cos(b) * np.sinh(b)) / (EI * a**3 * den)
    np.testing.assert_allclose(fr.H[:, 0, 0], h_vf, rtol=RECEPTANCE_RTOL)
    assert np.all(np.abs(fr.H[:, 0, 1]) < 1e-12 * np.abs(h_vf))  # straight: no coupling
    kappa = w * L / np.sqrt(ES / rhoS)
    np.testing.assert_allclose(
        fr.H[:, 1, 1], np.tan(kappa) / (ES * kappa / L), rtol=RECEPTANCE_RTOL
    )


def test_reciprocity() -> None:
    """Maxwell-Betti: on a pinned cantilever the pin angle per unit tip force equals the tip
    deflection per unit pin torque (the exact K(omega) is symmetric)."""
    h = 0.01
    arm = Manipulator(
        name="pinned root",
        links=(Link(length=1.0, material=STEEL, section=Rectangle(width=0.02, thickness=h)),),
        joints=(Joint(stiffness=0.0),),
    )
    fr = exact_frequency_response(
        arm,
        theory="euler-bernoulli",
        inputs=(JointTorque(1), PointForce(2, "y")),
        outputs=(JointAngle(1), PointMotion(2, "y")),
        omega=np.array([50.0, 400.0]),
    )
    np.testing.assert_allclose(fr.H[:, 0, 1], fr.H[:, 1, 0], rtol=1e-10)


def test_base_rotation_quasi_static(cantilever) -> None:
    link = cantilever.links[0]
    L, rhoS, EI = link.length, link.rhoS, link.EI
    w1 = analytic.solve(cantilever, theory="euler-bernoulli", modes=1).omega[0]
    fr = exact_frequency_response(
        cantilever,
        theory="euler-bernoulli",
        inputs=(BaseRotation(),),
        outputs=(PointMotion(2, "y"),),
        omega=np.array([1e-4 * w1]),
    )
    expected = -11 * rhoS * L**5 / (120 * EI)
    np.testing.assert_allclose(fr.H[0, 0, 0].real, expected, rtol=QUASI_STATIC_RTOL)


def _pinned(theory_link: Link) -> Manipulator:
    return Manipulator(name="pinned arm", links=(theory_link,), joints=(Joint(stiffness=0.0),))


@pytest.mark.parametrize("theory", ["euler-bernoulli", "timoshenko"])
def test_pinned_arm_zeros_are_clamped_frequencies(theory: str) -> None:
    """One link on a pinned shoulder, torque at the pin against its angle: the zeros of the
    exact receptance (found by brentq between its poles) are the clamped arm's frequencies."""
    link = Link(
        length=0.8,
        material=STEEL,
        section=Rectangle(width=0.03, thickness=0.02),
        tip_mass=0.4,
        tip_inertia=2e-4,
    )
    pinned = _pinned(link)
    clamped = Manipulator(name="clamped", links=(link,), joints=(Joint(),))
    poles = analytic.solve(pinned, theory=theory, modes=6).omega
    zeros = analytic.solve(clamped, theory=theory, modes=5).omega

    def h(w: float) -> float:
        fr = exact_frequency_response(
            pinned,
            theory=theory,
            inputs=(JointTorque(1),),
            outputs=(JointAngle(1),),
            omega=np.array([w]),
        )
        return float(fr.H[0, 0, 0].real)

    found = []
    for lo, hi in itertools.pairwise(poles[1:]):
        a, b = lo * (1 + 1e-9), hi * (1 - 1e-9)
        found.append(brentq(h, a, b, xtol=1e-12 * hi, rtol=1e-14))
    # the first zero lies between the rigid-body mode (0) and the first elastic pole
    found.insert(0, brentq(h, 1e-6 * poles[1], poles[1] * (1 - 1e-9), rtol=1e-14))
    np.testing.assert_allclose(found, zeros[: len(found)], rtol=1e-9)


def _has_elastic_joint(arm: Manipulator) -> bool:
    return any(not j.is_rigid for j in arm.joints)


@settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)
@given(arm=arms(max_links=3, slenderness=(5.0, 300.0)).filter(_has_elastic_joint))
def test_poles_and_zeros_interlace(arm: Manipulator) -> None:
    """Poles (the arm) and zeros (the arm with the joint locked) of a collocated torque/angle
    pair interlace, and the exact receptance has the sign of a driving point between them:
    positive on (z_{k-1}, w_k), negative on (w_k, z_k)."""
    joint = next(i for i, j in enumerate(arm.joints, start=1) if not j.is_rigid)
    theory = "euler-bernoulli"
    poles = analytic.solve(arm, theory=theory, modes=5).omega
    locked = arm.with_joint_stiffness(joint, None)
    zeros = analytic.solve(locked, theory=theory, modes=4).omega
    slack = 1e-9
    assert np.all(poles[:4] <= zeros * (1 + slack))
    assert np.all(zeros <= poles[1:] * (1 + slack))
    # the receptance's sign between distinct neighbours
    mids_pos, mids_neg = [], []
    edges = [0.0, *zeros]
    for k in range(4):
        lo, hi = edges[k], poles[k]
        if hi > lo * (1 + 1e-6) and hi > 0:
            mids_pos.append(0.5 * (lo + hi))
        lo, hi = poles[k], zeros[k]
        if hi > lo * (1 + 1e-6) and lo > 0:
            mids_neg.append(math.sqrt(lo * hi))
    grid = np.array(mids_pos + mids_neg)
    if grid.size == 0:
        return
    fr = exact_frequency_response(
        arm, theory=theory, inputs=(JointTorque(joint),), outputs=(JointAngle(joint),), omega=grid
    )
    h = fr.H[:, 0, 0].real
    assert np.all(h[: len(mids_pos)] > 0)
    assert np.all(h[len(mids_pos) :] < 0)


def test_damped_path_meets_undamped_path() -> None:
    """The complex nodal assembly (loss factor) tends to the solver's deformation-coordinate
    assembly as eta -> 0: with eta = 1e-10 they differ by about eta times the response's
    sensitivity plus the nodal path's rounding (measured 7e-10 at most)."""
    arm = load_case(CASES / "three_link_industrial.toml")
    arm = arm.with_joint_stiffness(2, 2e5).with_joint_stiffness(1, 5e5)
    ins = (JointTorque(2), PointForce(4, "y"), BaseRotation())
    outs = (JointAngle(2), PointMotion(4, "x"), Strain(1), Strain(2, 0.6, 0.02))
    w = 2 * math.pi * np.array([3.0, 17.0, 41.0, 130.0])
    a = exact_frequency_response(arm, inputs=ins, outputs=outs, omega=w)
    b = exact_frequency_response(arm, inputs=ins, outputs=outs, omega=w, loss_factor=1e-10)
    np.testing.assert_allclose(b.H, a.H, rtol=PATHS_RTOL)


def test_modal_model_converges_to_exact() -> None:
    """The exact modes' superposition with N modes approaches the exact receptance, faster
    with the static correction (the truncated modes' quasi-static share)."""
    arm = load_case(CASES / "three_link_industrial.toml").with_joint_stiffness(2, 2e5)
    ins, outs = (JointTorque(2),), (PointMotion(4, "y"), Strain(1))
    w1 = analytic.solve(arm, modes=1).omega[0]
    w = np.array([0.3, 1.7]) * w1
    exact = exact_frequency_response(arm, inputs=ins, outputs=outs, omega=w).H
    errs, errs_sc = [], []
    for n in (4, 8, 16):
        for sc, store in ((False, errs), (True, errs_sc)):
            mm = modal_model(arm, modes=n, inputs=ins, outputs=outs, static_correction=sc)
            h = mm.frequency_response(w).H
            store.append(np.abs(h - exact).max() / np.abs(exact).max())
    assert errs[2] < errs[0] and errs_sc[2] < errs_sc[0]
    assert all(s < e for s, e in zip(errs_sc, errs, strict=True))
    assert errs_sc[2] < 1e-4
