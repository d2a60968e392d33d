"""Element matrices against their closed forms and the properties they must have.

References: the interdependent-interpolation Timoshenko stiffness (Friedman and Kosmatka 1993,
Computers & Structures 47(3), 473-481, eq. 18), the consistent mass of the cubic Hermite beam
(Przemieniecki, Theory of Matrix Structural Analysis, 1968, eq. 11.42: rho S h / 420 [156, 22h,
54, -13h; ...]) and of the linear bar (rho S h / 6 [2, 1; 1, 2]); the static field equations of
docs/FORMULATION.md; zero strain energy of a rigid motion.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem.elements import (
    AXIAL_DOFS,
    BENDING_DOFS,
    DEFORMATION_DOFS,
    bending_shapes,
    deformation,
    deformation_transpose,
    element_matrices,
    shear_parameter,
)
from flexmodes.model import Link, Material, Rectangle

#: Matrices are sums of a few products of O(1) numbers: a few ulps, relative to their size.
ROUND_OFF = 1e-13

ALUMINIUM = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
THICK = Link(length=0.5, material=ALUMINIUM, section=Rectangle(width=0.05, thickness=0.1))
H = np.array([0.02, 0.05, 0.1, 0.25])


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def _sub(a: np.ndarray, dofs: tuple[int, ...]) -> np.ndarray:
    return a[np.ix_(range(a.shape[0]), dofs, dofs)]


def test_timoshenko_nodal_stiffness_is_the_closed_form():
    em = element_matrices(THICK, H, theory="timoshenko")
    phi = shear_parameter(THICK, H, "timoshenko")
    assert phi.min() > 0.1  # the shear terms are really exercised
    nodal = (1, 2, 4, 5)
    for j, (h, p) in enumerate(zip(H, phi, strict=True)):
        closed = (THICK.EI / ((1 + p) * h**3)) * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, (4 + p) * h * h, -6 * h, (2 - p) * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, (2 - p) * h * h, -6 * h, (4 + p) * h * h],
            ]
        )
        assert _rel(em.bending_stiffness[j][np.ix_(nodal, nodal)], closed) < ROUND_OFF


def test_hermite_mass_and_bar_mass_are_the_closed_forms():
    em = element_matrices(THICK, H, theory="euler-bernoulli")
    for j, h in enumerate(H):
        hermite = (THICK.rhoS * h / 420) * np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
        nodal = (1, 2, 4, 5)
        assert _rel(em.mass[j][np.ix_(nodal, nodal)], hermite) < ROUND_OFF
        bar = (THICK.rhoS * h / 6) * np.array([[2, 1], [1, 2]])
        assert _rel(em.mass[j][np.ix_((0, 3), (0, 3))], bar) < ROUND_OFF


def test_interdependent_shapes_solve_the_static_timoshenko_equations():
    """E I Psi'' + k G S (V' - Psi) = 0 and (V' - Psi)' = 0 for each nodal shape function."""
    xi = np.linspace(0.0, 1.0, 7)
    for h in H:
        phi = shear_parameter(THICK, h, "timoshenko")
        nv, dnv, npsi, dnpsi = bending_shapes(xi, h, phi)
        gamma = (dnv - npsi)[:, :4]
        assert np.allclose(gamma, gamma[0], rtol=0, atol=1e-12 * np.abs(gamma).max())
        # Psi is quadratic: Psi'' is the xi-derivative of dnpsi over h.
        d2psi = (dnpsi[-1, :4] - dnpsi[0, :4]) / h
        balance = THICK.EI * d2psi + THICK.kGS * gamma[0]
        assert np.abs(balance).max() < 1e-10 * THICK.kGS * np.abs(gamma).max()
        # Nodal values: V and Psi interpolate (v_a, psi_a, v_b, psi_b).
        assert np.allclose(nv[[0, -1]][:, :4], [[1, 0, 0, 0], [0, 0, 1, 0]], atol=1e-15)
        assert np.allclose(npsi[[0, -1]][:, :4], [[0, 1, 0, 0], [0, 0, 0, 1]], atol=1e-15)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
def test_rigid_motions_store_no_energy(theory):
    em = element_matrices(THICK, H, theory=theory)
    for j, h in enumerate(H):
        k = em.stiffness[j]
        translation_u = np.zeros(10)
        translation_u[[0, 3]] = 1.0
        translation_v = np.zeros(10)
        translation_v[[1, 4]] = 1.0
        rotation = np.zeros(10)
        rotation[[2, 5]] = 1.0
        rotation[4] = h
        for r in (translation_u, translation_v, rotation):
            assert np.abs(k @ r).max() < ROUND_OFF * np.abs(k).max()


def test_bubbles_are_stiffness_orthogonal_to_the_exact_static_shapes():
    """Integration by parts against the static equations: K between nodes and bubbles is 0."""
    em = element_matrices(THICK, H, theory="timoshenko")
    nodes, bubbles = [0, 1, 2, 3, 4, 5], [6, 7, 8, 9]
    k = em.stiffness
    assert np.abs(k[:, nodes][:, :, bubbles]).max() < ROUND_OFF * np.abs(k).max()
    assert np.abs(em.mass[:, nodes][:, :, bubbles]).max() > 0.0  # only the mass couples them


def test_mass_carries_the_element_mass_and_rotary_inertia():
    em = element_matrices(THICK, H, theory="timoshenko")
    for j, h in enumerate(H):
        for dofs in ((0, 3), (1, 4)):  # a unit translation, axial then transverse
            t = np.zeros(10)
            t[list(dofs)] = 1.0
            assert abs(t @ em.mass[j] @ t - THICK.rhoS * h) < ROUND_OFF * THICK.rhoS * h
        # A rigid rotation about the element's middle: rho I h + rho S h^3 / 12.
        r = np.zeros(10)
        r[[1, 2, 4, 5]] = (-h / 2, 1.0, h / 2, 1.0)
        expected = THICK.rhoI * h + THICK.rhoS * h**3 / 12
        assert abs(r @ em.mass[j] @ r - expected) < 1e-12 * expected


def test_unused_dofs_are_empty():
    eb = element_matrices(THICK, H, theory="euler-bernoulli")
    assert not eb.used[[7, 8, 9]].any() and eb.used[6]
    assert np.all(eb.mass[:, 7:, :] == 0) and np.all(eb.stiffness[:, :, 7:] == 0)
    linear = element_matrices(THICK, H, theory="timoshenko", axial="linear")
    assert not linear.used[6] and np.all(linear.mass[:, 6] == 0)
    assert set(AXIAL_DOFS) | set(BENDING_DOFS) == set(range(10))


def test_energy_in_deformation_coordinates_equals_the_quadratic_form():
    rng = np.random.default_rng(1)
    em = element_matrices(THICK, H, theory="timoshenko")
    local = rng.standard_normal((len(H), 10, 3))
    for j, h in enumerate(H):
        d = deformation(local[j : j + 1], h)[0]
        k_def = em.stiffness[j][np.ix_(DEFORMATION_DOFS, DEFORMATION_DOFS)]
        direct = local[j].T @ em.stiffness[j] @ local[j]
        assert _rel(d.T @ k_def @ d, direct) < 1e-12
        # deformation_transpose is the transpose of deformation.
        s = rng.standard_normal((1, 7, 3))
        lhs = np.einsum("am,am->m", local[j], deformation_transpose(s, h)[0])
        rhs = np.einsum("am,am->m", d, s[0])
        assert np.allclose(lhs, rhs, rtol=1e-13)
