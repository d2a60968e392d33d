"""Wittrick-Williams counting: the inertia count, the clamped-clamped member counts J0 and
the count J of whole manipulators, each against a brute-force count that does not use it.

The brute force for J0 is the member itself cut into p short pieces, clamped at both ends:
by the theorem applied to that structure, J_cc(member) = J0(pieces) + s{K_pieces}, and J0 of
a piece of length l vanishes below the Rayleigh bound derived here. For a clamped-clamped
Timoshenko piece (V = Psi = 0 at both ends), with the shear strain beta = V' - Psi,
V(x) = int_0^x (beta + Psi) gives int V^2 <= l^2 int (beta^2 + Psi^2), and Wirtinger's
inequality int Psi^2 <= (l / pi)^2 int Psi'^2, so the kinetic energy
int rho S V^2 + rho I Psi^2 <= rho S l^2 int beta^2 + (rho S l^2 + rho I)(l / pi)^2 int Psi'^2
against the strain energy k G S int beta^2 + E I int Psi'^2: every natural frequency obeys

    omega^2 >= min(k G S / (rho S l^2), pi^2 E I / ((rho S l^2 + rho I) l^2)),

(Euler-Bernoulli: k G S -> inf, rho I = 0), and a clamped-clamped bar omega >= pi c / l. So
s{K_pieces} alone is the member's clamped-clamped count wherever that bound holds.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import brentq

from analytic.dynamic_stiffness import assemble, dofs
from analytic.dynamic_stiffness.bordered import count, evaluate, member_j0, negative_count
from flexmodes import Joint, Link, Manipulator, Material, Rectangle, load_case

CASES = Path(__file__).resolve().parents[2] / "cases"
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")
STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
LINKS = {
    "slender": load_case(CASES / "two_link_paper.toml").links[1],  # L/h = 900
    "stubby": Link(length=0.2, material=STEEL, section=Rectangle(width=0.05, thickness=0.1)),
    "box": load_case(CASES / "three_link_industrial.toml").links[0],
}


def _pieces(link: Link, theory: str, omega_max: float) -> int:
    """Pieces short enough that none has a clamped-clamped frequency below omega_max (the
    Rayleigh bound of the module docstring, with a 20 % margin)."""
    tim = theory == "timoshenko"
    for p in range(1, 2000):
        ell = link.length / p
        bend = math.pi**2 * link.EI / ((link.rhoS * ell**2 + (link.rhoI if tim else 0.0)) * ell**2)
        shear = link.kGS / (link.rhoS * ell**2) if tim else math.inf
        axial = (math.pi * link.material.wave_speed / ell) ** 2
        if theory == "inextensible":
            axial = math.inf
        if min(bend, shear, axial) > (1.2 * omega_max) ** 2:
            return p
    raise AssertionError("no subdivision found")


def _clamped_count_by_pieces(link: Link, theory: str, omega: np.ndarray) -> np.ndarray:
    """s{K} of the link cut into pieces and clamped at both ends (the tip held by the
    constraints u(tip) = 0, Psi(tip) = 0 on the chain coordinates, imposed by a null-space
    basis)."""
    p = _pieces(link, theory, float(omega.max()))
    piece = replace(link, length=link.length / p, tip_mass=0.0, tip_inertia=0.0)
    chain = Manipulator(name="pieces", links=(piece,) * p, joints=(Joint(),) * p)
    dm = dofs(chain, theory)
    tip = np.vstack([dm.translations[-1], dm.gather[-1][5]])  # u and Psi of the far end
    basis = null_space(tip)
    k = assemble(chain, theory, omega)
    return negative_count(basis.T[None] @ k @ basis[None])


def _first_clamped(link: Link) -> float:
    return (4.730 / link.length) ** 2 * math.sqrt(link.EI / link.rhoS)


def test_negative_count_is_the_inertia() -> None:
    """Against eigvalsh, on random symmetric matrices, some with zero diagonals (forcing 2x2
    pivots), some low-rank plus or minus a shift (seven equal eigenvalues), some definite."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(400, 11, 11))
    a = a + np.swapaxes(a, 1, 2)
    a[::3, np.arange(11), np.arange(11)] = 0.0
    low = rng.normal(size=(100, 11, 4))
    shift = np.where(np.arange(100) % 2, 0.5, -0.5)[:, None, None]
    a[100:200] = low @ np.swapaxes(low, 1, 2) - shift * np.eye(11)
    a[200:220] = np.eye(11) * rng.uniform(0.1, 2.0, size=(20, 1, 11))
    a[220:240] = -a[200:220]
    expected = (np.linalg.eigvalsh(a) < 0).sum(axis=1)
    np.testing.assert_array_equal(negative_count(a), expected)


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("name", sorted(LINKS))
def test_member_j0_counts_the_clamped_clamped_frequencies(name: str, theory: str) -> None:
    """J0 of one link against the same link cut into pieces and clamped at both ends, over
    its first clamped-clamped frequencies (and, for the stubby link, past the Timoshenko
    cut-off, where the second spectrum begins)."""
    link = LINKS[name]
    # b up to 37 (eleven bending roots) for the slender links; past the cut-off for the
    # Timoshenko box and stubby links; the stubby link's many axial roots bound the rest
    top = 60.0 * _first_clamped(link)
    if theory == "timoshenko" and name != "slender":
        top = (2.2 if name == "stubby" else 1.5) * link.cutoff_omega
    elif name == "stubby" and theory == "euler-bernoulli":
        top = 12.0 * _first_clamped(link)
    omega = np.geomspace(0.05 * _first_clamped(link), top, 160)
    if theory == "timoshenko":
        wc = link.cutoff_omega
        omega = np.concatenate([omega, wc * np.array([0.999, 0.99999, 1.00001, 1.001])])
        omega = omega[omega <= top]
    got = member_j0(link, theory, omega)
    expected = _clamped_count_by_pieces(link, theory, omega)
    assert expected.max() >= 8  # the test reaches well into the spectrum
    np.testing.assert_array_equal(got, expected)


def test_euler_bernoulli_count_is_the_closed_form_one() -> None:
    """i - (1 - (-1)^i sgn(1 - cosh b cos b)) / 2 against the clamped-clamped roots
    b_k = 4.7300408, 7.8532046, 10.9956078, 14.1371655 (cos b cosh b = 1) and (2k + 1) pi / 2
    beyond, sampled halfway between them."""
    link = LINKS["box"]
    roots = np.array([4.7300408, 7.8532046, 10.9956078, 14.1371655])
    roots = np.concatenate([roots, (2 * np.arange(5, 40) + 1) * math.pi / 2])
    mids = np.concatenate([[2.0], 0.5 * (roots[1:] + roots[:-1])])
    scale = math.sqrt(link.EI / link.rhoS) / link.length**2
    omega = mids**2 * scale
    bending = member_j0(link, "inextensible", omega)  # no axial count: bending alone
    np.testing.assert_array_equal(bending, np.arange(mids.size))


def test_axial_count_is_the_floor() -> None:
    link = LINKS["box"]
    kappa = np.array([0.1, 3.0, 3.2, 6.2, 6.4, 31.3, 31.5])
    omega = kappa * link.material.wave_speed / link.length
    both = member_j0(link, "euler-bernoulli", omega)
    bending = member_j0(link, "inextensible", omega)
    np.testing.assert_array_equal(both - bending, np.floor(kappa / math.pi))


def _split(manipulator: Manipulator, parts: int) -> Manipulator:
    """Every link cut into ``parts`` collinear pieces joined rigidly, its body on the last."""
    links, joints = [], []
    for link, joint in zip(manipulator.links, manipulator.joints, strict=True):
        for k in range(parts):
            last = k == parts - 1
            links.append(
                replace(
                    link,
                    length=link.length / parts,
                    tip_mass=link.tip_mass if last else 0.0,
                    tip_inertia=link.tip_inertia if last else 0.0,
                )
            )
            joints.append(joint if k == 0 else Joint())
    return Manipulator(name=manipulator.name, links=tuple(links), joints=tuple(joints))


def _variants() -> dict[str, Manipulator]:
    arm = load_case(CASES / "three_link_industrial.toml")
    return {
        "rigid": arm,
        "elastic": arm.with_joint_stiffness(1, 3e5).with_joint_stiffness(2, 1e4),
        "pinned": arm.with_joint_stiffness(1, 0.0).with_joint_stiffness(3, 0.0),
        "paper": load_case(CASES / "two_link_paper.toml").thickened(25.0),
    }


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("arm", ["rigid", "elastic", "pinned", "paper"])
def test_count_does_not_depend_on_how_the_links_are_cut(arm: str, theory: str) -> None:
    """J is a property of the structure: cutting each link into three pieces changes every
    matrix and every J0 term but not the count."""
    manip = _variants()[arm]
    omega = np.geomspace(0.2, 8.0, 300) * _first_clamped(manip.links[0])
    np.testing.assert_array_equal(
        count(manip, theory, omega), count(_split(manip, 3), theory, omega)
    )


def test_count_between_the_cantilever_frequencies() -> None:
    """J at the midpoints of the slender cantilever's closed-form frequencies (bending roots of
    1 + cos b cosh b = 0, bar (2 m - 1) pi c / (2 L)) is the number of roots below."""
    arm = load_case(CASES / "cantilever_slender.toml")
    link = arm.links[0]
    b = np.array([1.8751041, 4.6940911, 7.8547574, 10.9955407])
    b = np.concatenate([b, (2 * np.arange(5, 60) - 1) * math.pi / 2])
    bend = b**2 * math.sqrt(link.EI / link.rhoS) / link.length**2
    axial = (2 * np.arange(1, 40) - 1) * math.pi * link.material.wave_speed / (2 * link.length)
    roots = np.sort(np.concatenate([bend, axial]))
    roots = roots[roots < bend[-1]]
    mids = 0.5 * (roots[1:] + roots[:-1])
    np.testing.assert_array_equal(count(arm, "euler-bernoulli", mids), np.arange(1, mids.size + 1))


#: Just below a jump, in the count's terms: far outside the rounding of the jump (a few
#: ulps) and far inside the gap to the nearest natural frequency of the cantilevers below
#: (relative gaps above 1e-4 in the closed forms of the test above).
BELOW_JUMP = 1e-10


@pytest.mark.parametrize("theory", THEORIES)
def test_count_on_a_member_jump_is_the_count_just_below(theory: str) -> None:
    """J counts the natural frequencies strictly below omega, so at a frequency where a
    member's J0 jumps (a clamped-clamped member frequency: axial k pi c / L, Euler-Bernoulli
    cos b cosh b = 1, Timoshenko pinned-pinned frequencies and the cut-off) it is J just
    below: the jump of J0 and the sign change of the stiffness that balances it may fall on
    neighbouring floating-point numbers. Midpoints of a uniform cantilever's axial
    frequencies (k -/+ 1/2) pi c / L land on k pi c / L exactly."""
    jumps = []
    for name in ("cantilever_slender", "cantilever_thick"):
        arm = load_case(CASES / f"{name}.toml")
        link = arm.links[0]
        c, ell = link.material.wave_speed, link.length
        om = []
        if theory != "inextensible":
            half = (np.arange(1, 80) - 0.5) * math.pi * c / ell
            om += [0.5 * (half[1:] + half[:-1]), np.arange(1, 80) * math.pi * c / ell]
        # the first clamped-clamped roots of cos b cosh b = 1, to rounding; further up they
        # come within e^-b of the cantilever's own roots (cos b cosh b = -1), natural
        # frequencies closer than BELOW_JUMP below
        b = [
            brentq(
                lambda x: math.cos(x) * math.cosh(x) - 1.0,
                (k + 0.3) * math.pi,
                (k + 0.7) * math.pi,
                xtol=1e-15,
            )
            for k in range(1, 5)
        ]
        om.append(np.array(b) ** 2 * math.sqrt(link.EI / link.rhoS) / ell**2)
        if theory == "timoshenko":
            om.append(np.array([link.cutoff_omega]))
        omega = np.concatenate(om)
        # every neighbouring float of each jump
        omega = (omega[:, None] * (1.0 + np.arange(-6, 7) * np.finfo(float).eps)).ravel()
        jumps.append((name, arm, omega))
    for name, arm, omega in jumps:
        on = count(arm, theory, omega)
        below = count(arm, theory, omega * (1.0 - BELOW_JUMP))
        bad = np.flatnonzero(on != below)
        assert bad.size == 0, f"{name}: J {on[bad[:3]]} at {omega[bad[:3]]}, {below[bad[:3]]} below"


@pytest.mark.parametrize("theory", THEORIES)
def test_rigid_body_modes_are_counted_just_above_zero(theory: str) -> None:
    """Each pin is a 0 Hz mode: J(0+) = number of pins (the null space of K(0) has that
    dimension, tests/analytic/test_dynamic_stiffness.py)."""
    arm = load_case(CASES / "three_link_industrial.toml")
    first = _first_clamped(arm.links[0])
    for pins in range(4):
        manip = arm
        for i in range(1, pins + 1):
            manip = manip.with_joint_stiffness(i, 0.0)
        tiny = np.array([1e-6, 1e-4]) * first
        np.testing.assert_array_equal(count(manip, theory, tiny), [pins, pins])


def test_bordering_leaves_the_count_unchanged() -> None:
    """Keeping every member block in bordered form (any choice is allowed) gives the same J
    and the same sign (-1)^s of det K."""
    arm = _variants()["elastic"]
    dm = dofs(arm, "timoshenko")
    omega = np.geomspace(0.2, 8.0, 200) * _first_clamped(arm.links[0])
    plain = evaluate(dm, omega, mask=np.zeros((omega.size, arm.n_links, 2), dtype=bool))
    full = evaluate(dm, omega, mask=np.ones((omega.size, arm.n_links, 2), dtype=bool))
    np.testing.assert_array_equal(plain.j, full.j)
    np.testing.assert_array_equal(plain.sign_k, full.sign_k)
    np.testing.assert_array_equal(plain.sign, plain.sign_k)  # nothing bordered
