"""The short cuts that cut fem's and exudyn's fixed costs give what the long ways give.

- Assembly: the CSR matrices built from a cached pattern (fem.assembly._cached_pattern) equal,
  bit for bit, those of scipy's COO conversion (the route above PATTERN_CACHE_MAX); the element
  matrices and the comparison meshes come from caches that are pure functions of frozen inputs.
- The sparse path's mass product (R W)^T (R W) (fem.spectrum._mass_root) against the factored
  W^T M_local W: the same eigenvalues to round-off.
- The Ritz step's clusters (fem.spectrum._clusters) are the connected components.
- A repeated solve, its comparison mesh answered from the cache, is the first one bit for bit.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import fem
import fem.assembly as assembly
import fem.modal as modal
import fem.spectrum as spectrum
from fem import exudyn_model
from flexmodes.cases import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"

#: Eigenvalues of the two forms of the mass product: both are backward stable products with
#: M, followed by the same Rayleigh-Ritz step; measured 2e-15 relative on the three-link arm.
ROUND_OFF = 1e-13


@pytest.fixture(scope="module")
def three_link():
    return load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_cached_pattern_gives_scipys_matrices_bit_for_bit(three_link, theory, monkeypatch):
    arms = [three_link, three_link.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)]
    for arm in arms:
        for elements in (1, 3, (2, 5, 4)):
            cached = fem.assemble(arm, theory=theory, elements=elements)
            with monkeypatch.context() as m:
                m.setattr(assembly, "PATTERN_CACHE_MAX", -1)
                plain = fem.assemble(arm, theory=theory, elements=elements)
            for name in ("stiffness", "axial_stiffness", "local_mass"):
                a, b = getattr(cached, name), getattr(plain, name)
                assert a.shape == b.shape and a.nnz == b.nnz, name
                assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
                assert np.array_equal(a.data, b.data), name


def test_cached_arrays_are_read_only(three_link):
    link = three_link.links[0]
    k, k_axial, m = assembly._link_matrices(link, link.length / 4, "timoshenko", "quadratic")
    assert not (k.flags.writeable or k_axial.flags.writeable or m.flags.writeable)
    lam = modal._coarse_eigenvalues(three_link, "timoshenko", (3, 3, 3), "quadratic", 5)
    assert not lam.flags.writeable
    uncached = modal._coarse_eigenvalues.uncached(
        three_link, "timoshenko", (3, 3, 3), "quadratic", 5
    )
    assert np.array_equal(lam, uncached)


def test_root_and_factored_mass_products_give_the_same_modes(three_link):
    model = fem.assemble(three_link, theory="timoshenko", elements=12)
    part = spectrum._partition(model)
    factor = spectrum.ScaledCholesky.of(part.k_ee)
    root = spectrum._mass_root(model)
    x = np.random.default_rng(3).standard_normal((model.n_dof, 4))
    # (R W)^T (R W) x is M x
    assert (
        np.abs(root.T @ (root @ x) - model.mass_action(x)).max()
        <= 1e-13 * np.abs(model.mass_action(x)).max()
    )
    lam_root, _ = spectrum._ritz(model, spectrum._sparse(part, factor, 10, 0, None, root), 0)
    lam_plain, _ = spectrum._ritz(model, spectrum._sparse(part, factor, 10, 0, None, None), 0)
    assert np.abs(lam_root / lam_plain - 1.0).max() < ROUND_OFF


def test_clusters_are_connected_components():
    coupled = np.zeros((7, 7), dtype=bool)
    for i, j in [(0, 3), (3, 5), (1, 6)]:
        coupled[i, j] = coupled[j, i] = True
    assert spectrum._clusters(coupled).tolist() == [0, 1, 2, 0, 4, 0, 1]
    assert spectrum._clusters(np.zeros((3, 3), dtype=bool)).tolist() == [0, 1, 2]


@pytest.mark.parametrize("solver", ["fem", "exudyn"])
def test_a_repeated_solve_is_the_first_bit_for_bit(three_link, solver):
    """The second call answers its comparison mesh from the cache: same frequencies, shapes
    and accuracy statement."""
    arm = three_link.with_angles([30.0, 60.0])
    solve = fem.solve if solver == "fem" else exudyn_model.solve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = solve(arm, theory="euler-bernoulli", modes=6, elements=8)
        second = solve(arm, theory="euler-bernoulli", modes=6, elements=8)
    assert np.array_equal(first.frequencies_hz, second.frequencies_hz)
    assert np.array_equal(first.shapes, second.shapes)
    assert np.array_equal(first.accuracy.frequency_error, second.accuracy.frequency_error)
    assert first.accuracy.warnings == second.accuracy.warnings


def test_exudyn_second_mesh_cache_equals_a_fresh_solve(three_link):
    arm = three_link.with_angles([10.0, 20.0])
    cached = exudyn_model._second_eigenvalues(arm, "euler-bernoulli", (4, 4, 4), 5)
    fresh = exudyn_model._second_eigenvalues.uncached(arm, "euler-bernoulli", (4, 4, 4), 5)
    assert np.array_equal(cached, fresh) and not cached.flags.writeable
