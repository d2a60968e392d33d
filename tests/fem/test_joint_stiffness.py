"""Elastic joints over the joint-stiffness sweep of the validation harness (the paper's Table 7).

k_T runs from 1e2 to 1e11 N m/rad, up to ~1e12 E I / L for the paper's two-link arm. The
reference is the exact solver's paper method, reached as an outside reference through the
harness dispatch (``flexmodes.solvers.solve(..., solver="analytic", method="paper")``; fem
itself never imports analytic). The stiff end is also checked against the rigid joint, which it
must approach as 1 / k_T, and the small meshes of the dense eigen path are checked on their own
(residuals, dense against sparse, positive eigenvalues), since the exact solver cannot judge a
coarse mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fem
from flexmodes.cases import load_case
from flexmodes.model import Manipulator
from flexmodes.solvers import solve as dispatch

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ["timoshenko", "euler-bernoulli", "inextensible"]

#: One a decade over the sweep of the validation harness, 1e2 ... 1e11 N m/rad.
STIFFNESSES = tuple(10.0**e for e in range(2, 12))

#: Joints given the spring (1-based; 1 is the shoulder).
JOINT_SETS = {"shoulder": (1,), "elbow": (2,), "both": (1, 2)}

#: The default mesh's promise: the first ten frequencies within 1e-6 of exact.
DEFAULT_MESH_TOL = 1e-6

#: The rigid joint as the limit, fem against fem on one mesh: to first order in its compliance
#: a spring lowers omega by (1 / 2) M_j^2 / (k_T phi^T K phi) (M_j the joint moment of the
#: rigid-joint mode), i.e. by C (E I / L) / k_T with C = kappa_j^2 L / (2 int kappa^2 dx). On
#: every bundled case C <= 2.0 was measured (high modes of a clamped end tend to 2); 4 leaves
#: margin. For the two-link arm at 1e11 the bound is 6e-12, well inside the issue's 1e-6.
COMPLIANCE_C = 4.0

#: Residual ||K phi - omega^2 M phi|| / ||K phi|| at <= 16 elements a link: round-off of
#: products with K, whose condition grows as (elements)^4 (as in test_invariances.py). A spring
#: written as k_T [[1, -1], [-1, 1]] on two absolute rotations left ~1e-4 here at 1e11.
RESIDUAL_TOL = 1e-6

#: Dense and sparse eigen paths on one model: both are Ritz-refined on the same energies, so
#: they differ by round-off only (measured <= 1e-12); also the round-off allowance of the
#: rigid limit.
ROUND_OFF = 1e-10


@pytest.fixture(scope="module")
def two_link() -> Manipulator:
    return load_case(CASES / "two_link_paper.toml")


def _sprung(man: Manipulator, joints: tuple[int, ...], k: float | None) -> Manipulator:
    for j in joints:
        man = man.with_joint_stiffness(j, k)
    return man


def _rigid_limit_tol(man: Manipulator, k: float) -> float:
    """Largest relative frequency change from the rigid joint allowed at k_T = ``k``."""
    return COMPLIANCE_C * max(link.EI / link.length for link in man.links) / k + ROUND_OFF


def _exact_hz(man: Manipulator, theory: str, modes: int = 10) -> np.ndarray:
    res = dispatch(man, solver="analytic", theory=theory, modes=modes, method="paper")
    return res.frequencies_hz


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a / b - 1| where b > 0, and |a - b| (which must then be exactly 0) where b = 0."""
    ok = b > 0
    return np.where(ok, np.abs(a / np.where(ok, b, 1.0) - 1.0), np.abs(a - b))


@pytest.mark.parametrize("theta2", [0.0, 45.0])
@pytest.mark.parametrize("theory", THEORIES)
def test_default_mesh_matches_the_exact_solver_over_the_sweep(two_link, theory, theta2):
    """Shoulder, elbow and both at every decade of k_T: within 1e-6 of the paper method, and at
    1e11 within the compliance bound (6e-12) of the rigid-joint fem."""
    base = two_link.with_angles([theta2])
    rigid = fem.solve(base, theory=theory, modes=10).frequencies_hz
    failures = []
    for name, joints in JOINT_SETS.items():
        for k in STIFFNESSES:
            man = _sprung(base, joints, k)
            res = fem.solve(man, theory=theory, modes=10)
            if not res.frequencies_hz[0] > 0.0:
                failures.append(f"{name} k_T={k:.0e}: f1 = {res.frequencies_hz[0]:.3g} Hz")
            f = res.frequencies_hz
            error = _rel(f, _exact_hz(man, theory)).max()
            if not error < DEFAULT_MESH_TOL:
                failures.append(f"{name} k_T={k:.0e}: {error:.2e} from exact")
            if k == STIFFNESSES[-1]:
                limit = _rel(f, rigid).max()
                if not limit < _rigid_limit_tol(man, k):
                    failures.append(f"{name} k_T={k:.0e}: {limit:.2e} from the rigid joint")
    assert not failures, "; ".join(failures)


@pytest.mark.parametrize("joints", [(2,), (1, 2)], ids=["elbow", "both"])
@pytest.mark.parametrize("elements", [16, 192])
def test_the_reported_failure(two_link, joints, elements):
    """Issue: theta_2 = 0, Timoshenko, k_T = 1e11, five modes raised LinAlgError on the dense
    path (16 elements) and came out 1.5 to 44 times too high on the sparse one (192, the
    default mesh then)."""
    base = two_link.with_angles([0.0])
    man = _sprung(base, joints, 1e11)
    f = fem.solve(man, theory="timoshenko", modes=5, elements=elements).frequencies_hz
    rigid = fem.solve(base, theory="timoshenko", modes=5, elements=elements).frequencies_hz
    assert _rel(f, rigid).max() < _rigid_limit_tol(base, 1e11)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("elements", [4, 16])
def test_dense_path_at_small_meshes_with_stiff_joints(two_link, theory, elements):
    """The dense inverted pencil at small meshes (it raised LinAlgError from k_T ~ 1e9 up):
    mass-normalised modes, small residuals, the sparse path's eigenvalues, positive
    eigenvalues from the inversion about 0 of a positive definite stiffness, and the rigid
    joint at 1e11."""
    base = two_link.with_angles([0.0])
    rigid = fem.eigen(fem.assemble(base, theory=theory, elements=elements), modes=10)
    for joints in JOINT_SETS.values():
        for k in (1e9, 1e10, 1e11):
            model = fem.assemble(_sprung(base, joints, k), theory=theory, elements=elements)
            dense = fem.eigen(model, modes=10, path="dense")
            assert dense.path == "dense"
            gram = dense.vectors.T @ (model.mass @ dense.vectors)
            assert np.abs(gram - np.eye(10)).max() < 1e-10
            assert np.all(dense.residuals < RESIDUAL_TOL), (joints, k, dense.residuals.max())
            sparse = fem.eigen(model, modes=10, path="sparse")
            assert _rel(sparse.eigenvalues, dense.eigenvalues).max() < ROUND_OFF
            # Nested conforming meshes: the coarse model's eigenvalue bounds the fine one's.
            assert dense.shift == 0.0 and dense.eigenvalues[0] > 0.0
            limit = _rel(dense.frequencies_hz, rigid.frequencies_hz).max()
            assert limit < _rigid_limit_tol(base, k), (joints, k, limit)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize(
    ("pinned", "stiff"), [(1, 2), (2, 1)], ids=["pinned-shoulder", "pinned-elbow"]
)
def test_a_pin_beside_a_stiff_spring(two_link, theory, pinned, stiff):
    """One joint a pin, the other at 1e11: an exact 0.0 Hz mode on both eigen paths, the rest
    against the exact solver (default mesh) and against the pin beside a rigid joint."""
    base = two_link.with_angles([45.0]).with_joint_stiffness(pinned, 0.0)
    man = base.with_joint_stiffness(stiff, 1e11)
    for elements in (4, 192):  # dense, then sparse
        sol = fem.eigen(fem.assemble(man, theory=theory, elements=elements), modes=8)
        assert sol.path == ("dense" if elements == 4 else "sparse")
        assert sol.eigenvalues[0] == 0.0 and sol.eigenvalues[1] > 0.0
        if elements == 4:
            assert np.all(sol.residuals < RESIDUAL_TOL)
        rigid = fem.eigen(fem.assemble(base, theory=theory, elements=elements), modes=8)
        limit = _rel(sol.frequencies_hz, rigid.frequencies_hz).max()
        assert limit < _rigid_limit_tol(man, 1e11), (elements, limit)
    assert _rel(sol.frequencies_hz, _exact_hz(man, theory, modes=8)).max() < DEFAULT_MESH_TOL


@pytest.mark.parametrize(
    ("case", "angles"),
    [("three_link_industrial.toml", [45.0, 90.0]), ("cantilever_slender.toml", None)],
)
def test_other_cases_at_both_ends_of_the_sweep(case, angles):
    """Every joint sprung at once, at the soft and the stiff end of the sweep; the stiff end
    against the rigid joints too (a three-link industrial arm is stiffer, E I / L = 2e5 N m:
    its 1e11 joints still lower the frequencies by ~4e-6, within the compliance bound)."""
    man0 = load_case(CASES / case)
    base = man0 if angles is None else man0.with_angles(angles)
    joints = tuple(range(1, base.n_links + 1))
    for theory in THEORIES:
        for k in (STIFFNESSES[0], STIFFNESSES[-1]):
            man = _sprung(base, joints, k)
            f = fem.solve(man, theory=theory, modes=10).frequencies_hz
            assert _rel(f, _exact_hz(man, theory)).max() < DEFAULT_MESH_TOL, (theory, k)
        rigid = fem.solve(base, theory=theory, modes=10).frequencies_hz
        assert _rel(f, rigid).max() < _rigid_limit_tol(base, STIFFNESSES[-1]), theory


def test_a_joint_spring_sits_alone_on_one_diagonal_entry(two_link):
    """The spring's DOF is the relative rotation delta: changing k_T changes K at (delta, delta)
    and nowhere else, so no entry of K carries -k_T (the block k_T [[1, -1], [-1, 1]] on two
    absolute rotations is what cost the digits)."""
    base = two_link.with_angles([45.0])
    for theory in THEORIES:
        soft = fem.assemble(_sprung(base, (1, 2), 1e3), theory=theory, elements=8)
        stiff = fem.assemble(_sprung(base, (1, 2), 1e11), theory=theory, elements=8)
        assert np.array_equal(soft.spring_dofs, stiff.spring_dofs)
        assert len(stiff.spring_dofs) == 2
        diff = (stiff.stiffness - soft.stiffness).tocoo()
        changed = diff.data != 0.0
        assert np.array_equal(diff.row[changed], diff.col[changed])
        assert set(diff.row[changed]) == set(stiff.spring_dofs)
        assert np.allclose(diff.data[changed], 1e11 - 1e3, rtol=1e-15, atol=0)
        # Link 2 reads its first rotation as psi_before + delta.
        q = np.random.default_rng(1).standard_normal((stiff.n_dof, 3))
        start = stiff.links[1].local_dofs(q)[0, 2]
        end = stiff.links[0].local_dofs(q)[-1, 5]
        assert np.allclose(start, end + q[stiff.spring_dofs[1]], rtol=1e-15, atol=0)
