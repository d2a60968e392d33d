"""The short cuts that cut fem's and exudyn's fixed costs give what the long ways give.

- Assembly: the CSR matrices built from a cached pattern (fem.assembly._cached_pattern) equal,
  bit for bit, those of scipy's COO conversion (the route above PATTERN_CACHE_MAX); the element
  matrices and the comparison meshes come from caches that are pure functions of frozen inputs.
- The sparse path's mass product (R W)^T (R W) (fem.spectrum._mass_root) against the factored
  W^T M_local W: the same eigenvalues to round-off.
- The Ritz step's clusters (fem.spectrum._clusters) are the connected components.
- A repeated solve, its comparison mesh answered from the cache, is the first one bit for bit.
- The posture-free part of a model (fem.assembly._posture_free: K, M_local, the meshes) and
  what fem.spectrum derives from it (the factors of K_ee and M_local, K_ee's condition) are
  shared by every posture of an arm and equal, bit for bit, what is computed afresh.
- The compiled short cuts of the sparse path (fem.spectrum._WhitenedMass, _csr_product, _csr_sum,
  _csr_transpose) give what scipy's public calls give, bit for bit.
- exudyn: the Lanczos solve in standard form on K_EE's banded Cholesky factor gives the
  eigenvalues of the shift-invert solve with SuperLU (the path of a wide band), and the joints
  linearised together those linearised one by one.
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


#: exudyn's two Lanczos paths (standard form on the banded factor, shift-invert in S's inner
#: product with SuperLU) against each other: both give Rayleigh quotients of converged vectors;
#: measured 2e-11 relative at most on the three-link arm (Euler-Bernoulli, 10 modes: the
#: shift-invert vectors carry eps lambda_k / lambda_1 of error).
LANCZOS_PATHS = 1e-9


def _model_arrays(model):
    """Every array of an assembled fem model, by name."""
    out = {}
    for name in ("stiffness", "axial_stiffness", "local_mass", "selection", "rigid_fields"):
        matrix = getattr(model, name)
        out.update({f"{name}.{a}": getattr(matrix, a) for a in ("data", "indices", "indptr")})
    out["frames"] = model.frames.toarray()
    for i, link in enumerate(model.links):
        for a in ("dofs", "frame_dofs", "frame", "tip_dofs", "k_def", "k_def_axial"):
            out[f"links[{i}].{a}"] = getattr(link, a)
    for a in ("spring_dofs", "spring_stiffness", "pin_dofs"):
        out[a] = getattr(model, a)
    return out


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_posture_free_part_is_shared_and_equals_a_fresh_assembly(three_link, theory):
    springy = three_link.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)
    for arm in (three_link, springy):
        first = fem.assemble(arm.with_angles([10.0, 20.0]), theory=theory, elements=(3, 5, 4))
        model = fem.assemble(arm.with_angles([-70.0, 0.0]), theory=theory, elements=(3, 5, 4))
        assert model.fixed is first.fixed and model.fixed.shared
        assert not model.stiffness.data.flags.writeable
        assembly._posture_free.cache_clear()
        fresh = fem.assemble(arm.with_angles([-70.0, 0.0]), theory=theory, elements=(3, 5, 4))
        assert fresh.fixed is not model.fixed
        ours, theirs = _model_arrays(model), _model_arrays(fresh)
        for name, value in ours.items():
            assert np.array_equal(value, theirs[name]), name


def test_a_large_model_is_not_kept(three_link, monkeypatch):
    monkeypatch.setattr(assembly, "PATTERN_CACHE_MAX", 10)
    a = fem.assemble(three_link, theory="timoshenko", elements=3)
    b = fem.assemble(three_link, theory="timoshenko", elements=3)
    assert a.fixed is not b.fixed and not a.fixed.shared
    # nothing is derived and kept from it either
    part = spectrum._partition(a)
    assert spectrum._stiffness_factor(a, part.k_ee) is not spectrum._stiffness_factor(a, part.k_ee)


def test_derived_factors_equal_fresh_ones(three_link):
    models = [
        fem.assemble(three_link.with_angles(angles), theory="timoshenko", elements=12)
        for angles in ([45.0, 90.0], [0.0, -30.0])
    ]
    part = spectrum._partition(models[0])
    kept = spectrum._stiffness_factor(models[0], part.k_ee)
    assert spectrum._stiffness_factor(models[1], part.k_ee) is kept
    fresh = spectrum.ScaledCholesky.of(part.k_ee)
    assert np.array_equal(kept.factor, fresh.factor) and np.array_equal(kept.scale, fresh.scale)
    assert not kept.factor.flags.writeable
    local = spectrum._local_mass_factor(models[1])
    assert np.array_equal(local.factor, spectrum.ScaledCholesky.of(models[1].local_mass).factor)
    condition = spectrum._stiffness_condition(models[0], kept)
    assert spectrum._stiffness_condition(models[1], kept) == condition
    assert condition == fresh.condition()  # the estimate draws nothing: the same afresh
    for model in models:  # the product with M its root gives is the factored one's
        root = spectrum._mass_root(model)
        x = np.random.default_rng(5).standard_normal((model.n_dof, 3))
        expected = model.mass_action(x)
        assert np.abs(root.T @ (root @ x) - expected).max() <= 1e-13 * np.abs(expected).max()


#: The axial share from the links' energies and the springs' against the diagonal of the
#: energy matrices: the same sums in another order (measured 7e-18).
SHARE_ROUND_OFF = 1e-14


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_solves_axial_share_is_axial_energy_fraction(three_link, theory):
    springy = three_link.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = fem.solve(springy, theory=theory, modes=8, elements=7)
    model = fem.assemble(springy, theory=theory, elements=7)
    expected = fem.axial_energy_fraction(model, fem.eigen(model, modes=8).vectors)
    expected[0] = np.nan  # the pin's rigid-body mode, as solve reports it
    assert np.array_equal(np.isnan(result.axial_energy_fraction), np.isnan(expected))
    assert np.nanmax(np.abs(result.axial_energy_fraction - expected)) < SHARE_ROUND_OFF


def test_stiffness_action_with_the_kept_scatter_is_k(three_link):
    springy = three_link.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)
    model = fem.assemble(springy, theory="timoshenko", elements=(3, 5, 4))
    x = np.random.default_rng(11).standard_normal((model.n_dof, 3))
    expected = model.stiffness @ x
    assert model.fixed.scatter is model.fixed.scatter  # made once
    found = model.stiffness_action(x)
    assert np.abs(found - expected).max() <= 1e-13 * np.abs(expected).max()


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
def test_exudyn_standard_form_lanczos_equals_the_superlu_path(three_link, theory, monkeypatch):
    pinned = three_link.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)
    for arm in (three_link, pinned):
        model = exudyn_model.build(arm, theory=theory, elements=10)
        lin = exudyn_model.linearise(model)
        banded = exudyn_model.eigen(model, lin, modes=8)
        with monkeypatch.context() as m:
            m.setattr(exudyn_model, "_BAND_LIMIT", -1)
            superlu = exudyn_model.eigen(model, lin, modes=8)
        assert "standard form" in banded.method and "shift-invert" in superlu.method
        lam, ref = banded.eigenvalues, superlu.eigenvalues
        assert np.array_equal(lam == 0.0, ref == 0.0)
        elastic = ref > 0.0
        assert np.abs(lam[elastic] / ref[elastic] - 1.0).max() < LANCZOS_PATHS
        assert banded.residuals.max() < 1e-14


def test_exudyn_joints_batched_equal_joints_one_by_one(three_link, monkeypatch):
    pinned = three_link.with_joint_stiffness(2, 0.0).with_joint_stiffness(3, 5e3)
    model = exudyn_model.build(pinned, theory="euler-bernoulli", elements=3)
    batched = exudyn_model.linearise(model)
    monkeypatch.setattr(exudyn_model, "JOINT_BATCH", 1)
    single = exudyn_model.linearise(model)
    # every item adds to its own coordinates only, so no entry sums two pieces: bit for bit
    for name in ("mass", "stiffness", "constraints", "joint_stiffness"):
        a, b = getattr(batched, name), getattr(single, name)
        assert a.shape == b.shape and (a != b).nnz == 0, name


@pytest.mark.parametrize("pinned", [False, True])
def test_whitened_operator_is_the_public_calls_bit_for_bit(three_link, pinned):
    arm = three_link.with_joint_stiffness(2, 0.0) if pinned else three_link
    model = fem.assemble(arm, theory="timoshenko", elements=9)
    part = spectrum._partition(model)
    factor = spectrum.ScaledCholesky.of(part.k_ee)
    root = None if pinned else spectrum._mass_root(model)
    op = spectrum._WhitenedMass(part, factor, root)
    rng = np.random.default_rng(11)
    for _ in range(3):  # the buffers are reused call after call
        y = rng.standard_normal(len(part.free))
        z = factor.whiten(y)
        s = part.schur_mass(z) if pinned else root.T @ (root @ z)
        expected = factor.whiten(s, transpose=True)
        assert np.array_equal(op.matvec(y), expected)
        assert np.array_equal(op @ y, expected)  # scipy's own checked route


def test_compiled_sparse_products_are_scipys_bit_for_bit(three_link):
    model = fem.assemble(three_link.with_angles([20.0, -40.0]), theory="timoshenko", elements=7)
    local = spectrum._local_mass_root(model)
    assert spectrum._compiled(model.selection, model.rigid_fields, model.frames, local)
    product = spectrum._csr_product(model.rigid_fields, model.frames)
    total = spectrum._csr_sum(model.selection, product)
    root = spectrum._csr_product(local, total)
    transpose = spectrum._csr_transpose(root)
    expected = [
        model.rigid_fields @ model.frames,
        model.selection + model.rigid_fields @ model.frames,
        (local @ (model.selection + model.rigid_fields @ model.frames)).tocsr(),
        root.T.tocsr(),
    ]
    for ours, theirs in zip((product, total, root, transpose), expected, strict=True):
        assert ours.shape == theirs.shape
        for a in ("indptr", "indices", "data"):
            assert np.array_equal(getattr(ours, a), getattr(theirs, a)), a
    assert np.array_equal(spectrum._mass_root(model).data, expected[2].data)
    assert not spectrum._compiled(model.selection.tocsc())
