"""The exudyn model builder: what it builds, the reduction, joints, invariances, contract.

References are properties that need no stored number: total mass and rotary inertia of the
manipulator (sums of rho S L, M_i, J_i and the second moments of the links about O_1),
static tip deflections P L^3 / (3 E I) + P L / (k G S) (Timoshenko), P L^3 / (3 E I)
(Euler-Bernoulli) and P L / (E S) (axial) of a cantilever under a unit load, exudyn's own
eigen solver and element interpolation, eigenvalue interlacing under a rank-one stiffness
change or an added constraint, and invariances of the spectrum (theta_1, mirror postures).
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from fem import exudyn_model as em
from flexmodes.cases import load_case
from flexmodes.errors import SolverError
from flexmodes.model import STATIONS_PER_LINK, Joint, Manipulator

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli")

#: Sums of a few hundred positive terms (mass, inertia) agree to rounding.
SUM_TOL = 1e-12
#: Nodal tip deflections of both elements are exact for a tip load (cubic Hermite represents
#: the cubic exactly; the 3-node beam with reduced shear integration is nodally exact);
#: the solve loses a few digits to the condition number of K (measured 1e-13).
STATIC_TOL = 1e-10
#: exudyn's own route (dense SVD null space of C, dense eigh) carries rounding of the size of
#: its pin eigenvalue, 9e-4 (rad/s)^2 against 5e3 for the first elastic one: 2e-7 relative.
EXUDYN_EIGEN_TOL = 1e-6
#: Station maps and exudyn's element output are the same polynomials evaluated two ways.
INTERPOLATION_TOL = 1e-12
#: The three-link arm's eigenvalues carry rounding of about 1e-11 relative (stiff links,
#: high first frequency): invariances and interlacing hold to that.
STIFF_ARM_TOL = 1e-9
#: The slender two-link arm's first mode (0.2 Hz, nearly a rigid rotation of links with
#: L/h = 833) carries the rounding of exudyn's K entries amplified by K / (omega_1^2 M):
#: measured 6e-8 (8 elements) for a rotation of the whole arm by theta_1, and 1e-9 in the
#: shape of its pinned-elbow 0 Hz mode.
SLENDER_ARM_TOL = 1e-6
#: A joint spring of 1e11 N m/rad against links with E I / L = 2.2e5 N m: frequency shifts of
#: order (E I / L) / k_T = 2e-6.
STIFF_SPRING_TOL = 1e-5


def _case(name: str) -> Manipulator:
    return load_case(CASES / name)


def _three_link(angles=(45.0, 90.0)) -> Manipulator:
    return _case("three_link_industrial.toml").with_angles(list(angles))


def _rigid_motions(model: em.ExudynModel) -> np.ndarray:
    """Unit x and y translations and a unit rotation about O_1, shape (N, 3).

    Every node's (ux, uy) moves with the body; GE2D and joint-body nodes also rotate (their
    third coordinate), ANCF slopes turn with the tangent (slope_x, slope_y) -> (-t_y, t_x).
    """
    mbs = model.mbs
    motions = np.zeros((model.n_coordinates, 3))
    for node in range(mbs.systemData.NumberOfNodes()):
        idx = list(mbs.systemData.GetNodeLTGODE2(node))
        if not idx:
            continue
        ref = np.asarray(mbs.GetNodeParameter(node, "referenceCoordinates"), dtype=float)
        motions[idx[0], 0] = 1.0
        motions[idx[1], 1] = 1.0
        motions[idx[0], 2] = -ref[1]
        motions[idx[1], 2] = ref[0]
        if len(idx) == 3:
            motions[idx[2], 2] = 1.0
        else:
            motions[idx[2], 2] = -ref[3]
            motions[idx[3], 2] = ref[2]
    return motions


# --------------------------------------------------------------------------------------------
# The public contract
# --------------------------------------------------------------------------------------------


def test_solve_returns_the_common_result():
    manipulator = _three_link()
    result = em.solve(manipulator, theory="timoshenko", modes=6, elements=4)
    assert result.solver == "exudyn"
    assert result.theory == "timoshenko"
    assert result.angles_deg == (0.0, 45.0, 90.0)
    assert result.shapes.shape == (6, 3 * STATIONS_PER_LINK, 2)
    assert result.axial_energy_fraction.shape == (6,)
    assert np.all((result.axial_energy_fraction >= 0) & (result.axial_energy_fraction <= 1))
    d = result.details
    assert d["elements"] == [4, 4, 4]
    assert d["mesh"] == "given"
    assert d["nodes_per_link"] == [9, 9, 9]
    assert d["coordinates"] == 3 * 3 * 9 - 2 * 3  # rigid joints share their node
    assert d["constraints"] == 3
    assert d["reduced_size"] == d["coordinates"] - d["constraints"]
    assert len(d["residuals"]) == 6
    assert max(d["residuals"]) < 1e-8
    for key in ("time_build_s", "time_linearise_s", "time_solve_s", "time_axial_energy_s"):
        assert d[key] >= 0.0


def test_inextensible_is_refused():
    with pytest.raises(SolverError) as info:
        em.solve(_three_link(), theory="inextensible")
    assert info.value.solver == "exudyn"
    assert "inextensible" in str(info.value)


@pytest.mark.parametrize("elements", [0, -3, 2.5, True, (4, 4), (4, 0, 4), (4, 4, 4.0), "444"])
def test_bad_elements_are_refused(elements):
    with pytest.raises(ValueError, match="elements"):
        em.build(_three_link(), theory="timoshenko", elements=elements)


@pytest.mark.parametrize("theory", THEORIES)
def test_elements_per_link(theory):
    """A sequence gives each link its own mesh; the model's mass does not depend on it."""
    manipulator = _three_link()
    model = em.build(manipulator, theory=theory, elements=(3, 5, 2))
    per_node = 2 if theory == "timoshenko" else 1
    assert model.elements == (3, 5, 2)
    assert [len(nodes) for nodes in model.link_nodes] == [per_node * n + 1 for n in (3, 5, 2)]
    assert [len(e) for e in model.link_elements] == [3, 5, 2]
    mass = em.linearise(model).mass
    r = _rigid_motions(model)
    assert r[:, 0] @ (mass @ r[:, 0]) == pytest.approx(manipulator.total_mass, rel=SUM_TOL)
    result = em.solve(manipulator, theory=theory, modes=3, elements=[3, 5, 2])
    assert result.details["elements"] == [3, 5, 2]
    assert result.details["mesh"] == "given"


@pytest.mark.parametrize("modes", [0, 1.0, False])
def test_bad_modes_are_refused(modes):
    with pytest.raises(ValueError, match="modes"):
        em.solve(_three_link(), modes=modes, elements=2)


@pytest.mark.parametrize("elements", [2, None])
def test_too_many_modes_is_an_impossible_request(elements):
    """A ValueError (exit 2, as with fem), raised before any model is built: at most the
    model's degrees of freedom (9 for 2 cables), or those at MAX_ELEMENTS a link."""
    cantilever = _case("cantilever_slender.toml")
    modes = 50 if elements else 10**9
    with pytest.raises(ValueError, match="degrees of freedom") as info:
        em.solve(cantilever, theory="euler-bernoulli", modes=modes, elements=elements)
    assert not isinstance(info.value, SolverError)
    most = em.reduced_size(
        cantilever, theory="euler-bernoulli", elements=elements or em.MAX_ELEMENTS
    )
    assert f"at most {most}" in str(info.value)


def test_exudyn_writes_no_files_and_prints_nothing(tmp_path, monkeypatch, capfd):
    """Also above 1000 coordinates, where exudyn's dense solver type prints a warning."""
    monkeypatch.chdir(tmp_path)
    for theory in THEORIES:
        result = em.solve(_three_link(), theory=theory, modes=4, elements=64)
        assert result.details["coordinates"] > 1000 or theory == "euler-bernoulli"
    assert os.listdir(tmp_path) == []
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


# --------------------------------------------------------------------------------------------
# The model has the mass and stiffness it should
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
def test_total_mass_and_rotary_inertia(theory):
    """e^T M e for rigid motions: translation -> sum(rho S L + M_i); rotation about O_1 ->
    sum over links of rho S (L r0^2 + L^2 r0 . t + L^3 / 3) (+ rho I L with rotary inertia)
    + sum(J_i + M_i |O_{i+1}|^2)."""
    manipulator = _three_link()
    model = em.build(manipulator, theory=theory, elements=5)
    mass = em.linearise(model).mass
    r = _rigid_motions(model)
    energy = np.einsum("ij,ij->j", r, mass @ r)
    assert energy[0] == pytest.approx(manipulator.total_mass, rel=SUM_TOL)
    assert energy[1] == pytest.approx(manipulator.total_mass, rel=SUM_TOL)
    origins = manipulator.joint_positions
    phi = manipulator.absolute_angles
    inertia = 0.0
    for i, link in enumerate(manipulator.links):
        r0, t = origins[i], np.array([math.cos(phi[i]), math.sin(phi[i])])
        L = link.length
        inertia += link.rhoS * (L * r0 @ r0 + L**2 * r0 @ t + L**3 / 3)
        inertia += link.tip_inertia + link.tip_mass * origins[i + 1] @ origins[i + 1]
        if theory == "timoshenko":
            inertia += link.rhoI * L
    assert energy[2] == pytest.approx(inertia, rel=SUM_TOL)


@pytest.mark.parametrize("theory", THEORIES)
def test_static_tip_deflection(theory):
    """Unit tip loads on a cantilever at theta_1 = 30 deg, across and along the link."""
    link = _case("cantilever_thick.toml").links[0]
    manipulator = Manipulator(name="rotated", links=(link,), joints=(Joint(30.0, None),))
    model = em.build(manipulator, theory=theory, elements=4)
    lin = em.linearise(model)
    t = em.relative_coordinates(model).basis
    phi = math.radians(30.0)
    across = np.array([-math.sin(phi), math.cos(phi)])
    along = np.array([math.cos(phi), math.sin(phi)])
    L = link.length
    bending = L**3 / (3 * link.EI) + (L / link.kGS if theory == "timoshenko" else 0.0)
    # exudyn's stiffness on the constrained coordinates, and the deflated one solved for
    # the modes (each link's stiffness on its elastic coordinates only): the same statics
    # the global x and y displacement of the free end (the last link's last beam node)
    tip = model.link_nodes[-1][-1] + np.arange(2)
    for k_r in ((t.T @ lin.stiffness @ t).tocsc(), em.eigen(model, lin, modes=1).stiffness):
        for direction, expected in ((across, bending), (along, L / link.ES)):
            load = np.zeros(model.n_coordinates)
            load[tip] = direction
            q = t @ spla.spsolve(k_r, t.T @ load)
            assert q[tip] @ direction == pytest.approx(expected, rel=STATIC_TOL)


# --------------------------------------------------------------------------------------------
# The reduction and the interpolation are exudyn's own
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
def test_reduction_matches_exudyns_eigen_solver(theory):
    """A small model with a pinned shoulder and an elastic elbow (exudyn's dense route)."""
    manipulator = _three_link().with_joint_stiffness(1, 0.0).with_joint_stiffness(2, 1e6)
    model = em.build(manipulator, theory=theory, elements=2)
    found = em.eigen(model, em.linearise(model), modes=8)
    values, _ = model.mbs.ComputeODE2Eigenvalues(
        simulationSettings=em.simulation_settings(),
        numberOfEigenvalues=8,
        useAbsoluteValues=False,
    )
    values = np.asarray(values)
    assert found.eigenvalues[0] == 0.0
    assert abs(values[0]) < EXUDYN_EIGEN_TOL * values[1]
    assert np.allclose(found.eigenvalues[1:], values[1:], rtol=EXUDYN_EIGEN_TOL, atol=0)


@pytest.mark.parametrize("theory", THEORIES)
def test_relative_coordinates_are_an_exact_sparse_basis(theory):
    """B spans the null space of the constraints: C B = 0 to rounding, N - n_constraints
    independent columns; row k of B holds the coordinate's own elastic coordinate and the
    frame of its link, which depends on at most psi and the end cross-section (3 or 4
    coordinates) of each earlier link."""
    manipulator = _three_link().with_joint_stiffness(2, 1e5).with_joint_stiffness(1, 0.0)
    model = em.build(manipulator, theory=theory, elements=3)
    lin = em.linearise(model)
    relative = em.relative_coordinates(model)
    t = relative.basis
    assert t.shape == (model.n_coordinates, model.n_coordinates - model.n_constraints)
    assert relative.size == em.reduced_size(manipulator, theory=theory, elements=3)
    assert abs(lin.constraints @ t).max() < 1e-15 * abs(lin.constraints).max() * 10
    assert np.linalg.matrix_rank(t.toarray()) == t.shape[1]
    per_row = np.diff(t.indptr)
    assert per_row.max() <= 1 + 3 + manipulator.n_links * 5
    assert relative.pins.tolist() == [0]
    # no stiffness acts on a pin's psi, a spring's acts on its psi alone
    k_z = em.eigen(model, lin, modes=2).stiffness.toarray()
    assert not k_z[0].any()
    psi = relative.joint[1]
    assert k_z[psi, psi] == pytest.approx(1e5, rel=1e-15)
    assert np.count_nonzero(k_z[psi]) == 1


@pytest.mark.parametrize("theory", THEORIES)
def test_pieces_add_up_to_exudyns_linearisation_of_the_whole(theory):
    """M, K and C from the pieces (runs of elements, joints) against exudyn's dense
    ComputeLinearizedSystem of the assembled model, with springs, a pin, bodies and a link
    longer than one piece; and the coordinates and equations numbered as exudyn does. The
    elements of a link are linearised as one (em._alike_elements): K to the rounding of the
    nodes' positions."""
    arm = _three_link().with_joint_stiffness(2, 1e5).with_joint_stiffness(3, 0.0)
    elements = (em.SEGMENT_ELEMENTS + 3, 2, 5)
    model = em.build(arm, theory=theory, elements=elements)
    lin = em.linearise(model)
    m, k, _, c = model.mbs.ComputeLinearizedSystem(
        em.simulation_settings(),
        projectIntoConstraintNullspace=False,
        returnConstraintJacobian=True,
    )
    for mine, whole in ((lin.mass, m), (lin.constraints, np.asarray(c).T)):
        assert abs(mine.toarray() - whole).max() <= 1e-14 * abs(whole).max()
    # K's link blocks come from one element of each link (em._alike_elements): they differ
    # from each element's own by the rounding of its stored nodes' positions, eps x / h at a
    # distance x from the origin (measured 45 and 75 eps of the largest entry at x / h = 201)
    x_over_h = max(
        arm.total_length * n / link.length for link, n in zip(arm.links, elements, strict=True)
    )
    tolerance = np.finfo(float).eps * x_over_h
    assert abs(lin.stiffness.toarray() - k).max() <= tolerance * abs(k).max()
    data = model.mbs.systemData
    for node in range(data.NumberOfNodes()):
        if data.GetNodeLTGODE2(node):
            assert model.mbs.GetNodeODE2Index(node) == model.items.node_coordinates[node]
    for number, equation in enumerate(model.items.object_equations):
        if equation >= 0:
            assert list(data.GetObjectLTGAE(number)) == [equation]
    assert sum(lin.link_stiffness).nnz + lin.joint_stiffness.nnz >= lin.stiffness.nnz


@pytest.mark.parametrize("theory", THEORIES)
def test_one_element_a_link_gives_the_axial_only_models_stiffness(theory):
    """The axial stiffness scattered from one element a link (the axial energy shares)
    against exudyn's linearisation of a whole second model with bending, shear and the
    springs set to zero: equal to rounding (measured 5e-15 of the largest entry), on links
    of different lengths, meshes and orientations, with a pin, springs and bodies."""
    arm = _three_link((30.0, -120.0)).with_joint_stiffness(2, 1e5).with_joint_stiffness(3, 0.0)
    model = em.build(arm, theory=theory, elements=(4, 7, 3))
    whole = em._build(arm, theory=theory, elements=model.elements, parts=em._AXIAL_ONLY)
    expected = em._linearise_items(whole.items, joints=False).link_stiffness
    found = em._axial_link_stiffness(model)
    assert len(found) == arm.n_links
    for mine, theirs in zip(found, expected, strict=True):
        assert abs(mine - theirs).max() <= SUM_TOL * abs(theirs).max()


@pytest.mark.parametrize("elements", [3, (2, 5, 3)])
@pytest.mark.parametrize("theory", THEORIES)
def test_station_maps_are_exudyns_interpolation(theory, elements):
    manipulator = _three_link()
    model = em.build(manipulator, theory=theory, elements=elements)
    q = np.random.default_rng(7).standard_normal(model.n_coordinates)
    u, v = model.station_u @ q, model.station_v @ q
    for i, link in enumerate(manipulator.links):
        x = np.linspace(0.0, link.length, STATIONS_PER_LINK)
        g = em.element_displacement(model, q, i + 1, x)
        c, s = math.cos(manipulator.absolute_angles[i]), math.sin(manipulator.absolute_angles[i])
        rows = slice(i * STATIONS_PER_LINK, (i + 1) * STATIONS_PER_LINK)
        assert np.allclose(u[rows], c * g[:, 0] + s * g[:, 1], atol=INTERPOLATION_TOL)
        assert np.allclose(v[rows], -s * g[:, 0] + c * g[:, 1], atol=INTERPOLATION_TOL)


# --------------------------------------------------------------------------------------------
# Joints
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
def test_elbow_stiffness_sweep_interlaces_pin_and_rigid(theory):
    """A spring is a rank-one positive stiffness change: eigenvalues rise with k_T and stay
    between the pin's (k_T = 0, one more 0 Hz mode) and the next one up; a rigid joint adds a
    constraint, so it bounds them above and is itself below the next one."""
    arm = _three_link()
    stiffnesses = [0.0, 1e2, 1e4, 1e6, 1e8, 1e11]
    lam = [
        em.solve(arm.with_joint_stiffness(2, k), theory=theory, modes=8, elements=4).omega ** 2
        for k in stiffnesses
    ]
    rigid = em.solve(arm, theory=theory, modes=8, elements=4).omega ** 2
    slack = 1.0 + STIFF_ARM_TOL
    assert lam[0][0] == 0.0
    for lo, hi in itertools.pairwise(lam):
        assert np.all(lo <= hi * slack)
        assert np.all(hi[:-1] <= lo[1:] * slack)
    assert np.all(lam[-1] <= rigid * slack)
    assert np.all(rigid[:-1] <= lam[0][1:] * slack)
    assert np.allclose(lam[-1], rigid, rtol=STIFF_SPRING_TOL, atol=0)
    # k_T = 1e2 is as good as a pin except for its own, now elastic, mode
    assert 0.0 < lam[1][0] < 1e-3 * lam[0][1]


@pytest.mark.parametrize("theory", THEORIES)
def test_pins_give_exact_zeros(theory):
    arm = _three_link().with_joint_stiffness(1, 0.0).with_joint_stiffness(3, 0.0)
    result = em.solve(arm, theory=theory, modes=5, elements=3)
    assert result.frequencies_hz[:2].tolist() == [0.0, 0.0]
    assert result.frequencies_hz[2] > 0.1
    assert np.isnan(result.axial_energy_fraction[:2]).all()


@pytest.mark.parametrize("elements", [3, 16, 30])
@pytest.mark.parametrize("angle", [0.0, 90.0])
@pytest.mark.parametrize("theory", THEORIES)
def test_pinned_elbow_of_the_slender_arm_gives_an_exact_zero(theory, angle, elements):
    """Axis-aligned cables: exudyn's bending entries carry rounding of the axial ones (E S / h
    times a rounding-level strain), 8e3 times an entry-wise bound eps |q|^T |K| |q| on the
    pin's zero eigenvalue; the norm-wise bound accepts it (these meshes, and 16, that of the
    default mesh's pre-solve, were refused before)."""
    arm = _case("two_link_paper.toml").with_angles([angle]).with_joint_stiffness(2, 0.0)
    result = em.solve(arm, theory=theory, modes=3, elements=elements)
    assert result.frequencies_hz[0] == 0.0
    assert result.frequencies_hz[1] > 0.1


@pytest.mark.parametrize("theory", THEORIES)
def test_joint_body_stays_on_link_i_minus_1(theory):
    """With a pinned elbow the 0 Hz mode turns link 2 and the payload rigidly about the
    elbow while link 1 stays still; its modal inertia about the elbow is
    rho S L2^3 / 3 (+ rho I L2) + M2 L2^2 + J2, without J1, which sits on link 1's side."""
    arm = _case("two_link_paper.toml").with_angles([45.0]).with_joint_stiffness(2, 0.0)
    model = em.build(arm, theory=theory, elements=6)
    found = em.eigen(model, em.linearise(model), modes=2)
    q = found.vectors[:, 0]  # M-normalised: q^T M q = 1
    v = (model.station_v @ q).reshape(2, STATIONS_PER_LINK)
    link = arm.links[1]
    x = np.linspace(0.0, link.length, STATIONS_PER_LINK)
    angle = v[1, -1] / link.length
    assert np.allclose(v[1], angle * x, atol=SLENDER_ARM_TOL * abs(angle))
    assert np.allclose(v[0], 0.0, atol=SLENDER_ARM_TOL * abs(angle))
    inertia = link.rhoS * link.length**3 / 3 + link.tip_mass * link.length**2 + link.tip_inertia
    if theory == "timoshenko":
        inertia += link.rhoI * link.length
    assert 1.0 / angle**2 == pytest.approx(inertia, rel=SLENDER_ARM_TOL)


# --------------------------------------------------------------------------------------------
# Invariances of the spectrum
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize(
    ("case", "angles", "tol"),
    [
        ("three_link_industrial.toml", (45.0, 90.0), STIFF_ARM_TOL),
        ("two_link_paper.toml", (45.0,), SLENDER_ARM_TOL),
    ],
)
def test_theta_1_and_mirror_postures_change_nothing(theory, case, angles, tol):
    arm = _case(case).with_angles(list(angles))
    base = em.solve(arm, theory=theory, modes=10, elements=8).frequencies_hz
    turned = replace(arm, joints=(replace(arm.joints[0], angle_deg=37.0), *arm.joints[1:]))
    mirrored = arm.with_angles([-a for a in angles])
    for other in (turned, mirrored):
        f = em.solve(other, theory=theory, modes=10, elements=8).frequencies_hz
        assert np.allclose(f, base, rtol=tol, atol=0)


@pytest.mark.parametrize("theory", THEORIES)
def test_posture_is_honoured(theory):
    """Folding the elbow changes the spectrum (axial and bending couple), and the mode shapes
    come out on the folded geometry: the elbow's global displacement is continuous."""
    arm = _case("two_link_paper.toml")
    straight = em.solve(arm.with_angles([0.0]), theory=theory, modes=6, elements=6)
    folded = em.solve(arm.with_angles([90.0]), theory=theory, modes=6, elements=6)
    assert np.abs(folded.frequencies_hz / straight.frequencies_hz - 1).max() > 1e-2
    end_1, start_2 = STATIONS_PER_LINK - 1, STATIONS_PER_LINK
    assert np.allclose(folded.points[end_1], folded.points[start_2])
    assert np.allclose(folded.points[-1], arm.with_angles([90.0]).joint_positions[-1])
    assert np.allclose(folded.shapes[:, end_1], folded.shapes[:, start_2], atol=1e-9)
