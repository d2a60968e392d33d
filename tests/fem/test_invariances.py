"""Invariances, limits and residuals of the fem model: checks that need no reference value."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import fem
from fem.spectrum import DENSE_MAX_DOF
from flexmodes.cases import load_case
from flexmodes.model import Manipulator

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ["timoshenko", "euler-bernoulli", "inextensible"]

#: Frequencies of the same structure described in rotated or mirrored frames: the element
#: matrices differ in round-off only, and the Ritz step keeps low eigenvalues to ~1e-12.
ROUND_OFF = 1e-10

#: Residual ||K phi - omega^2 M phi|| / ||K phi|| at a mesh of <= 64 elements a link: round-off
#: of products with K, whose condition grows as (elements)^4 (~1e-7 at 64 elements a link).
RESIDUAL_TOL = 1e-6

ELEMENTS = 24


@pytest.fixture(scope="module")
def three_link() -> Manipulator:
    return load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])


@pytest.fixture(scope="module")
def two_link() -> Manipulator:
    return load_case(CASES / "two_link_paper.toml").thickened(10.0)


def _f(man: Manipulator, theory: str, modes: int = 10, elements: int = ELEMENTS) -> np.ndarray:
    return fem.solve(man, theory=theory, modes=modes, elements=elements).frequencies_hz


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    ok = b > 0
    return float(np.max(np.abs(a[ok] / b[ok] - 1)))


@pytest.mark.parametrize("theory", THEORIES)
def test_theta1_changes_nothing(three_link, theory):
    base = _f(three_link, theory)
    for theta1 in (30.0, -117.0, 90.0):
        joints = (replace(three_link.joints[0], angle_deg=theta1), *three_link.joints[1:])
        turned = replace(three_link, joints=joints)
        assert _rel(_f(turned, theory), base) < ROUND_OFF


@pytest.mark.parametrize("theory", THEORIES)
def test_mirrored_posture_has_the_same_frequencies(three_link, theory):
    mirrored = three_link.with_angles([-45.0, -90.0])
    assert _rel(_f(mirrored, theory), _f(three_link, theory)) < ROUND_OFF


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("joint", [1, 2])
def test_a_pin_gives_an_exact_zero_mode(two_link, theory, joint):
    pinned = two_link.with_joint_stiffness(joint, 0.0)
    res = fem.solve(pinned, theory=theory, modes=6, elements=ELEMENTS)
    assert res.frequencies_hz[0] == 0.0
    assert res.frequencies_hz[1] > 0.0
    assert np.isnan(res.axial_energy_fraction[0])
    assert np.all(np.isfinite(res.axial_energy_fraction[1:]))


def test_two_pins_give_two_zero_modes_on_both_eigen_paths(three_link):
    pinned = three_link.with_joint_stiffness(1, 0.0).with_joint_stiffness(3, 0.0)
    for elements in (4, 40):  # dense, then sparse
        model = fem.assemble(pinned, theory="timoshenko", elements=elements)
        sol = fem.eigen(model, modes=5)
        assert sol.path == ("dense" if model.n_dof <= DENSE_MAX_DOF else "sparse")
        assert list(sol.eigenvalues[:2]) == [0.0, 0.0]
        assert sol.eigenvalues[2] > 0.0
        assert np.all(sol.residuals < RESIDUAL_TOL)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("joint", [1, 2])
def test_a_stiff_spring_tends_to_the_rigid_joint(two_link, theory, joint):
    """The frequency shift of a joint spring k_T falls as 1 / k_T (first-order compliance)."""
    rigid = _f(two_link, theory, modes=6)
    scale = two_link.links[0].EI / two_link.links[0].length  # N m/rad
    shifts = []
    for factor in (1e4, 1e6):
        spring = two_link.with_joint_stiffness(joint, factor * scale)
        f = _f(spring, theory, modes=6)
        assert np.all(f <= rigid * (1 + ROUND_OFF))  # a spring only softens
        shifts.append(np.max(1 - f / rigid))
    assert shifts[1] < 1e-5
    assert shifts[0] / shifts[1] == pytest.approx(100.0, rel=0.05)


def test_inextensible_is_euler_bernoulli_without_axial_modes():
    """A straight cantilever: bending and axial motion decouple, so removing the axial strain
    leaves the Euler-Bernoulli bending frequencies unchanged."""
    man = load_case(CASES / "cantilever_slender.toml")
    eb = fem.solve(man, theory="euler-bernoulli", modes=12, elements=ELEMENTS)
    ix = fem.solve(man, theory="inextensible", modes=10, elements=ELEMENTS)
    bending = eb.frequencies_hz[eb.axial_energy_fraction < 0.5][:10]
    assert _rel(ix.frequencies_hz, bending) < ROUND_OFF


def test_inextensible_links_do_not_stretch(three_link):
    res = fem.solve(three_link, theory="inextensible", modes=8, elements=ELEMENTS)
    model = fem.assemble(three_link, theory="inextensible", elements=ELEMENTS)
    sol = fem.eigen(model, modes=8)
    x = np.tile(np.linspace(0.0, 1.2, 9), (3, 1))
    u, _ = fem.local_displacements(model, sol.vectors, x)
    assert np.allclose(u, u[:, :, :1], rtol=0, atol=1e-12 * np.abs(u).max())
    assert np.all(res.axial_energy_fraction == 0.0)


@pytest.mark.parametrize("theory", THEORIES)
def test_modes_are_mass_normalised_with_small_residuals(three_link, theory):
    for elements in (6, 64):
        model = fem.assemble(three_link, theory=theory, elements=elements)
        sol = fem.eigen(model, modes=10)
        gram = sol.vectors.T @ (model.mass @ sol.vectors)
        assert np.abs(gram - np.eye(10)).max() < 1e-10
        assert np.all(sol.residuals < RESIDUAL_TOL)
        # The residual measured directly with the assembled K, as the issue states it.
        kv = model.stiffness @ sol.vectors
        direct = np.linalg.norm(kv - model.mass @ sol.vectors * sol.eigenvalues, axis=0)
        assert np.all(direct / np.linalg.norm(kv, axis=0) < RESIDUAL_TOL)


@pytest.mark.parametrize("theory", THEORIES)
def test_dense_and_sparse_paths_agree(three_link, theory):
    model = fem.assemble(three_link, theory=theory, elements=16)
    dense = fem.eigen(model, modes=10, path="dense")
    sparse = fem.eigen(model, modes=10, path="sparse")
    assert _rel(sparse.eigenvalues, dense.eigenvalues) < ROUND_OFF
    assert dense.shift == sparse.shift == 0.0  # K without the pins' twists is definite


@pytest.mark.parametrize("theory", THEORIES)
def test_shapes_are_continuous_at_the_joints(three_link, theory):
    res = fem.solve(three_link, theory=theory, modes=10, elements=ELEMENTS)
    per_link = 21
    for i in range(1, three_link.n_links):
        end = res.shapes[:, i * per_link - 1]
        start = res.shapes[:, i * per_link]
        assert np.abs(end - start).max() < 1e-12
    # The clamped shoulder does not move.
    assert np.abs(res.shapes[:, 0]).max() < 1e-14


def test_frequencies_fall_monotonically_under_refinement(three_link):
    """Nested conforming meshes: Rayleigh-Ritz upper bounds that decrease."""
    previous = None
    for elements in (2, 4, 8, 16):
        f = _f(three_link, "euler-bernoulli", elements=elements)
        if previous is not None:
            assert np.all(f <= previous * (1 + ROUND_OFF))
        previous = f
