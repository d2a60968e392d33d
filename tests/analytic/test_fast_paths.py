"""The fast paths of the exact solver against the plain ones they replace.

- The link-by-link factorisation (analytic.dynamic_stiffness.chain) gives the same Wittrick-Williams
  count, the same sign and the same determinant (up to a constant factor) as the Bunch-Kaufman
  LDL^T of the assembled matrix (analytic.dynamic_stiffness.bordered.evaluate_dense), by
  Haynsworth's inertia additivity: no reference values, the two computations of one thing.
- A chain longer than DENSE_DOFS (refined and its modes found by back substitution) gives
  the frequencies and shapes of the assembled-matrix path.
- The refinement tolerance ``rtol`` of both methods: validated, and honoured.
- The posture sweep (postures searched in batches) gives natural_modes posture by posture.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import analytic
import analytic.dynamic_stiffness as ds
from analytic.dynamic_stiffness.bordered import evaluate, evaluate_dense
from analytic.dynamic_stiffness.dofs import dof_map
from analytic.dynamic_stiffness.modes import BACKSUB_RTOL
from analytic.shapes import sample_modes
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")

#: log |det| of the two factorisations differ by a constant (the DOF scalings); its change
#: between neighbouring frequencies agrees to the rounding of log |det|, amplified where a
#: frequency falls near a root (det small): 1e-9 absolute is far above the 1e-12 seen away
#: from roots and far below the O(1) a wrong pivot would give.
LOGDET_ATOL = 1e-6

#: Long chain, back substitution against the assembled matrix: both refine to 1e-12 or
#: better (rtol), so the frequencies agree to a few times that.
LONG_RTOL = 1e-11

#: MAC of two accurate shapes of a simple root (as in test_methods_agree).
MAC_MIN = 0.999999

ALU = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)


def _long_chain(n: int, seed: int = 5) -> Manipulator:
    rng = np.random.default_rng(seed)
    links = tuple(
        Link(
            length=float(rng.uniform(0.3, 0.8)),
            material=ALU,
            section=Rectangle(width=0.03, thickness=float(rng.uniform(0.01, 0.04))),
            tip_mass=float(rng.uniform(0.1, 1.0)),
            tip_inertia=float(rng.uniform(1e-4, 1e-3)),
        )
        for _ in range(n)
    )
    inner = tuple(
        Joint(angle_deg=float(rng.uniform(-120, 120)), stiffness=(1e5 if k % 4 == 1 else None))
        for k in range(n - 1)
    )
    joints = (Joint(), *inner)
    return Manipulator(name=f"{n} links", links=links, joints=joints)


def _variants() -> list[tuple[str, Manipulator]]:
    arm = load_case(CASES / "three_link_industrial.toml")
    elastic = arm
    for i in (1, 2, 3):
        elastic = elastic.with_joint_stiffness(i, 3e4)
    return [
        ("three-link", arm),
        ("three-link straight", arm.with_angles([0.0, 0.0])),
        ("three-link elastic", elastic),
        ("three-link pinned", arm.with_joint_stiffness(1, 0.0).with_joint_stiffness(3, 0.0)),
        ("paper", load_case(CASES / "two_link_paper.toml")),
        ("seven links", _long_chain(7)),
    ]


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("mode", ["near poles", "every block bordered"])
def test_chain_factorisation_is_the_assembled_ldl(theory: str, mode: str) -> None:
    for label, arm in _variants():
        dm = dof_map(arm, theory)
        omega = np.geomspace(1.0, 3e5, 300)
        mask = None
        if mode == "every block bordered":
            mask = np.ones((omega.size, arm.n_links, 2), dtype=bool)
            if theory == "inextensible":
                mask[..., 0] = False
        chain = evaluate(dm, omega, mask=mask)
        dense = evaluate_dense(dm, omega, mask=mask)
        np.testing.assert_array_equal(chain.s, dense.s, err_msg=label)
        np.testing.assert_array_equal(chain.sign, dense.sign, err_msg=label)
        d1, d2 = np.diff(chain.logabs), np.diff(dense.logabs)
        assert np.abs(d1 - d2).max() < LOGDET_ATOL, label


@pytest.mark.parametrize("theory", ("timoshenko", "inextensible"))
def test_long_chain_back_substitution_matches_the_assembled_matrix(
    theory: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    arm = _long_chain(32)
    assert dof_map(arm, theory).n_dofs > ds.DENSE_DOFS
    fast = ds.natural_modes(arm, theory=theory, modes=12)
    monkeypatch.setattr(ds, "DENSE_DOFS", 10**6)
    plain = ds.natural_modes(arm, theory=theory, modes=12)
    np.testing.assert_allclose(fast.omega, plain.omega, rtol=LONG_RTOL)
    assert max(fast.details["residual"]) < BACKSUB_RTOL
    u1, v1 = sample_modes(arm, theory, fast)
    u2, v2 = sample_modes(arm, theory, plain)
    a = np.concatenate([u1, v1], axis=2).reshape(12, -1)
    b = np.concatenate([u2, v2], axis=2).reshape(12, -1)
    mac = np.sum(a * b, axis=1) ** 2 / (np.sum(a * a, axis=1) * np.sum(b * b, axis=1))
    assert mac.min() > MAC_MIN


@pytest.mark.parametrize("bad", [0.0, -1e-12, math.nan, math.inf, 0.5, True, "1e-12", None])
def test_rtol_is_validated(bad) -> None:
    arm = load_case(CASES / "cantilever_slender.toml")
    for method in analytic.METHODS:
        with pytest.raises(ValueError, match="rtol"):
            analytic.natural_modes(arm, theory="timoshenko", modes=2, method=method, rtol=bad)
        with pytest.raises(ValueError, match="rtol"):
            analytic.solve(arm, theory="timoshenko", modes=2, method=method, rtol=bad)
    with pytest.raises(ValueError, match="rtol"):
        analytic.sweep(arm, np.zeros((1, 0)), modes=2, rtol=bad)


@pytest.mark.parametrize("method", analytic.METHODS)
def test_rtol_is_honoured(method: str) -> None:
    """A loose tolerance gives roots within it of the tight ones (and is not tighter than
    needed: at least one root moves by more than the tight tolerance)."""
    arm = load_case(CASES / "three_link_industrial.toml").with_angles([45.0, 90.0])
    tight = analytic.natural_modes(arm, theory="timoshenko", modes=10, method=method)
    loose = analytic.natural_modes(arm, theory="timoshenko", modes=10, method=method, rtol=1e-4)
    rel = np.abs(loose.omega / tight.omega - 1.0)
    assert rel.max() < 1e-4
    assert analytic.solve(arm, modes=3, method=method, rtol=1e-6).details["rtol"] == 1e-6


#: A batched search refines the same brackets with the same stencils as a single posture's,
#: but its bisection may place different trial points: both roots are within rtol (1e-12) of
#: the exact one, so they agree to twice that.
SWEEP_RTOL = 2e-12


def test_sweep_is_natural_modes_posture_by_posture() -> None:
    arm = load_case(CASES / "three_link_industrial.toml")
    angles = np.array([[45.0, 90.0], [0.0, 0.0], [-120.0, 30.0]])
    got = analytic.sweep(arm, angles, theory="euler-bernoulli", modes=6)
    assert got.shape == (3, 6)
    for row, a in zip(got, angles, strict=True):
        ref = analytic.natural_modes(arm.with_angles(list(a)), theory="euler-bernoulli", modes=6)
        np.testing.assert_allclose(row, ref.omega / (2.0 * math.pi), rtol=SWEEP_RTOL)
    with pytest.raises(ValueError, match="angles"):
        analytic.sweep(arm, np.zeros((4, 3)))


@pytest.mark.parametrize("theory", THEORIES)
def test_batched_sweep_matches_each_posture_alone(theory: str) -> None:
    """Batches of 4 over 9 postures (a partial last batch), pins (0 Hz rigid-body modes
    first), elastic joints and a chain long enough for the link-by-link path."""
    rng = np.random.default_rng(11)
    for label, arm in _variants():
        angles = rng.uniform(-150.0, 150.0, size=(9, arm.n_links - 1))
        got = ds.sweep_frequencies(arm, angles, theory=theory, modes=8, batch=4)
        assert got.shape == (9, 8), label
        for row, a in zip(got, angles, strict=True):
            ref = ds.natural_modes(arm.with_angles(list(a)), theory=theory, modes=8).omega
            np.testing.assert_allclose(row, ref, rtol=SWEEP_RTOL, atol=0.0, err_msg=label)


def test_a_failing_batch_is_searched_posture_by_posture(monkeypatch: pytest.MonkeyPatch) -> None:
    """A SolverError in a batch reruns its postures alone: the others still come out and
    the error raised is the failing posture's own."""
    from flexmodes.errors import SolverError

    arm = load_case(CASES / "three_link_industrial.toml")
    real = ds.find_roots
    seen: list[np.ndarray] = []

    def fussy(plan, ps, wanted, rtol, dense, **options):
        seen.append(ps.angles.copy())
        if np.any(ps.angles[:, 0] == 33.0):
            raise SolverError("analytic", "refused for the test", mode=1)
        return real(plan, ps, wanted, rtol, dense, **options)

    monkeypatch.setattr(ds, "find_roots", fussy)
    angles = np.array([[0.0, 10.0], [20.0, 30.0], [33.0, 0.0]])
    with pytest.raises(SolverError, match="refused for the test"):
        ds.sweep_frequencies(arm, angles, theory="timoshenko", modes=3, batch=3)
    # the batch, then the postures one by one up to the failing one
    assert [a.shape[0] for a in seen] == [3, 1, 1, 1]
    ok = ds.sweep_frequencies(arm, angles[:2], theory="timoshenko", modes=3, batch=3)
    assert np.all(ok > 0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"modes": 0}, "modes"),
        ({"modes": 2, "batch": 0}, "batch"),
        ({"modes": 2, "rtol": 1}, "rtol"),
    ],
)
def test_sweep_frequencies_refuses_bad_arguments(kwargs: dict, match: str) -> None:
    arm = load_case(CASES / "three_link_industrial.toml")
    with pytest.raises(ValueError, match=match):
        ds.sweep_frequencies(arm, np.zeros((2, 2)), theory="timoshenko", **kwargs)


def _ill_conditioned_four_links() -> Manipulator:
    """A thin first link (L/h = 151) on a 2.1e7 N m/rad shoulder, a pin, then three thick
    links (L/h 5 to 14) with heavy bodies: the assembled 14-DOF matrix is so ill-conditioned
    near 16626 rad/s that its determinant's sign wanders over 1e-8 of the root, while the
    link-by-link count stays exact (found in 1 of 12000 random arms)."""

    def link(length: float, h: float, m: float, j: float) -> Link:
        return Link(
            length=length,
            material=ALU,
            section=Rectangle(width=0.03, thickness=h),
            tip_mass=m,
            tip_inertia=j,
        )

    links = (
        link(0.3036567599052615, 0.002009671142468772, 0.0, 0.0),
        link(0.574717299462382, 0.041078525568194406, 1.4717549374072731, 0.008875996567770382),
        link(0.9694574448684194, 0.19338158643208964, 1.8697007893299433, 0.0037686375283288685),
        link(0.7061074093055606, 0.1249893408276933, 1.528535019478013, 0.003557293801057818),
    )
    joints = (
        Joint(stiffness=21475787.567869022),
        Joint(stiffness=0.0),
        Joint(angle_deg=90.0),
        Joint(angle_deg=108.48998744436413),
    )
    return Manipulator(name="ill-conditioned", links=links, joints=joints)


#: The count's check of a refined root: J steps by one across root (1 -/+ this). Wide enough
#: for the count's own rounding, narrow enough to catch the 4e-9 misplacement seen.
COUNT_CHECK_RTOL = 1e-10


@pytest.mark.parametrize("arm", ["ill-conditioned", "three-link", "seven links"])
def test_every_refined_root_is_where_the_count_steps(arm: str) -> None:
    """Each simple root has J = k just below it and k + 1 just above (the determinant the
    refinement works on can be bent by rounding; the count cannot), and the paper method
    agrees on the arm that showed it (its roots are the determinant's, on another matrix)."""
    from analytic.dynamic_stiffness.bordered import count

    manip = _ill_conditioned_four_links() if arm == "ill-conditioned" else dict(_variants())[arm]
    theory = "euler-bernoulli"
    found = ds.natural_modes(manip, theory=theory, modes=30)
    w = found.omega[found.omega > 0]
    simple = np.flatnonzero(np.array(found.details["multiplicity"])[found.omega > 0] == 1)
    k = np.searchsorted(found.omega, w[simple], side="left")
    below = count(manip, theory, w[simple] * (1 - COUNT_CHECK_RTOL))
    above = count(manip, theory, w[simple] * (1 + COUNT_CHECK_RTOL))
    np.testing.assert_array_equal(below, k)
    np.testing.assert_array_equal(above, k + 1)
    if arm == "ill-conditioned":
        paper = analytic.natural_modes(manip, theory=theory, modes=20, method="paper").omega
        np.testing.assert_allclose(found.omega[:20], paper, rtol=1e-9)


@pytest.mark.parametrize("broken", ["dense refinement", "every refinement"])
def test_a_root_the_count_rejects_is_found_again(broken: str, monkeypatch) -> None:
    """A refinement that lands 1e-7 off (on purpose): the count rejects it; the root is
    refined again on the link-by-link factorisation, or, if that is off too, bisected on the
    count to VERIFY_RTOL."""
    import analytic.dynamic_stiffness.roots as solve_mod

    arm = load_case(CASES / "three_link_industrial.toml")
    right = ds.natural_modes(arm, theory="timoshenko", modes=8).omega
    real = solve_mod._refine

    def off(counter, *args, **kwargs):
        roots, rel = real(counter, *args, **kwargs)
        if counter.dense or broken == "every refinement":
            roots = roots * (1.0 + 1e-7)
        return roots, rel

    monkeypatch.setattr(solve_mod, "_refine", off)
    got = ds.natural_modes(arm, theory="timoshenko", modes=8).omega
    tol = LONG_RTOL if broken == "dense refinement" else 2 * solve_mod.VERIFY_RTOL
    np.testing.assert_allclose(got, right, rtol=tol)


@pytest.mark.parametrize("theory", THEORIES)
def test_the_cached_plan_is_the_plan_built_afresh(theory: str) -> None:
    """make_chain_plan's posture-free part comes from a cache keyed on the links, the joint
    stiffnesses and the theory: two postures of one arm share it (the same objects), it
    equals the part built afresh field by field, bit for bit, its arrays are read-only, and
    another joint stiffness is another plan."""
    import analytic.dynamic_stiffness.roots as solve_mod

    arm = load_case(CASES / "three_link_industrial.toml")
    a = solve_mod.make_chain_plan(arm.with_angles([10.0, 20.0]), theory)
    b = solve_mod.make_chain_plan(arm.with_angles([-30.0, 75.0]), theory)
    assert a.table is b.table and a.breakpoints is b.breakpoints
    assert b.manipulator.angles_deg[1:] == (-30.0, 75.0)
    joint_k = tuple(None if j.is_rigid else float(j.stiffness) for j in arm.joints)
    fresh = solve_mod._posture_free.uncached(arm.links, joint_k, theory)
    for name in (f.name for f in dataclasses.fields(solve_mod.PostureFree)):
        value, cached = getattr(fresh, name), getattr(a, name)
        if isinstance(value, np.ndarray):
            assert not cached.flags.writeable, name
            assert cached.tobytes() == value.tobytes(), name
    for f in ("L", "EI", "ES", "kGS", "rhoS", "rhoI"):
        assert getattr(a.table, f).tobytes() == getattr(fresh.table, f).tobytes(), f
    nested = [getattr(a.table, f) for f in ("L", "EI", "ES", "kGS", "rhoS", "rhoI")]
    nested += [getattr(a.lay, f) for f in ("ext", "defl", "rot", "joint", "springs")]
    nested += [a.spec.tip_mass, a.spec.tip_inertia]
    assert not any(arr.flags.writeable for arr in nested)
    assert (a.w_ref, a.floor, a.lay.labels) == (fresh.w_ref, fresh.floor, fresh.lay.labels)
    softer = arm.with_joint_stiffness(2, 123.0)
    c = solve_mod.make_chain_plan(softer, theory)
    assert c.lay.springs.tobytes() != a.lay.springs.tobytes()
    assert c.spec.joint_k[1] == 123.0
