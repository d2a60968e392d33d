"""The exact solver's statement of its own accuracy, checked against independent roots, and the
arms on which the exact methods once failed.

Reference roots come from a shooting determinant in multiple-precision arithmetic (mpmath): the
equations of docs/FORMULATION.md as a first-order system per link, y' = A(omega) y with
y = (U, V, Psi, N, T, M), whose transfer matrix expm(A L) is carried through the joints (their
bodies, springs, pins and rotations) from the base to the end effector; the natural
frequencies are the zeros of the 3 + p by 3 + p determinant of the end conditions (p pinned
elbows, each a free rotation and a zero moment). It shares no code with either exact method.
Each root is computed at two precisions that must agree to 1e-20, raised until they do.

Every test here failed before the fix it names: the stated accuracy (``details["accuracy"]``,
the result's ``accuracy.frequency_error``) must bound the true error, and where it cannot be
the requested ``rtol`` the solver says so.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import mpmath as mp
import numpy as np
import pytest
from arm_strategies import MATERIALS

import analytic
from analytic.dynamic_stiffness.bordered import count, member_j0
from analytic.dynamic_stiffness.chain import condense_joint
from flexmodes.errors import AccuracyWarning, SolverError
from flexmodes.model import Circle, Joint, Link, Manipulator, Material, Rectangle, Tube

#: Two precisions of the reference must agree to this (relative) before a root is used.
REFERENCE_RTOL = 1e-20

#: A root is accurate to its stated accuracy; the reference itself is exact to 1e-20, and a
#: double holds the true root to half an ulp (1.1e-16), which the statement's floor of 4 ulps
#: covers.
STATED_MARGIN = 1.0

#: ||M(0) c|| / (||M(0)|| ||c||) of a rigid-body mode's kinematic coefficients: rounding of
#: the 6 x 6 solves and of the product, a few hundred ulps at most (4e-23 measured).
RIGID_RESIDUAL = 1e-13


# --------------------------------------------------------------------------------------------
# The reference
# --------------------------------------------------------------------------------------------


def _transfer(link: Link, theory: str, w2: mp.mpf) -> mp.matrix:
    """expm(A L) of one link on (U, V, Psi, N, T, M): the axial pair (U, N) and the bending
    quadruple (V, Psi, T, M) apart (they decouple along a link)."""
    length = mp.mpf(link.length)
    rho_s = mp.mpf(link.rhoS)
    axial = mp.matrix(2, 2)
    if theory != "inextensible":
        axial[0, 1] = 1 / mp.mpf(link.ES)  # U' = N / E S
    axial[1, 0] = -w2 * rho_s  # N' = -omega^2 rho S U
    bend = mp.matrix(4, 4)
    bend[0, 1] = 1  # V' = Psi (+ T / k G S)
    bend[1, 3] = 1 / mp.mpf(link.EI)  # Psi' = M / E I
    bend[2, 0] = -w2 * rho_s  # T' = -omega^2 rho S V
    bend[3, 2] = -1  # M' = -T (- omega^2 rho I Psi)
    if theory == "timoshenko":
        bend[0, 2] = 1 / mp.mpf(link.kGS)
        bend[3, 1] = -w2 * mp.mpf(link.rhoI)
    ta, tb = mp.expm(axial * length), mp.expm(bend * length)
    out = mp.zeros(6, 6)
    for i, si in enumerate((0, 3)):
        for j, sj in enumerate((0, 3)):
            out[si, sj] = ta[i, j]
    for i, si in enumerate((1, 2, 4, 5)):
        for j, sj in enumerate((1, 2, 4, 5)):
            out[si, sj] = tb[i, j]
    return out


def shooting_determinant(arm: Manipulator, theory: str, omega) -> mp.mpf:
    """The determinant of the end conditions (rows scaled to unit norm) at omega, rad/s."""
    w2 = mp.mpf(omega) ** 2
    joints = arm.joints
    pins = [i for i in range(1, arm.n_links) if joints[i].is_pin]
    size = 3 + len(pins)
    state = mp.zeros(6, size)  # the state as a combination of the unknowns
    if joints[0].is_rigid:
        state[3, 0] = state[4, 1] = state[5, 2] = 1  # N, T, M free; U = V = Psi = 0
    else:
        state[3, 0] = state[4, 1] = state[2, 2] = 1
        state[5, 2] = mp.mpf(joints[0].stiffness)  # M = k Psi
    rows = []
    for i, link in enumerate(arm.links):
        if i > 0:
            theta = mp.radians(mp.mpf(joints[i].angle_deg))
            c, s = mp.cos(theta), mp.sin(theta)
            prev = arm.links[i - 1]
            mass, inertia = mp.mpf(prev.tip_mass), mp.mpf(prev.tip_inertia)
            new = mp.zeros(6, size)
            for col in range(size):
                u, v, psi, n, t, m = (state[r, col] for r in range(6))
                a, b = n - w2 * mass * u, t - w2 * mass * v
                moment = m - w2 * inertia * psi
                new[0, col], new[1, col] = c * u + s * v, -s * u + c * v
                new[3, col], new[4, col] = c * a + s * b, -s * a + c * b
                new[5, col] = moment
                if joints[i].is_rigid or joints[i].is_pin:
                    new[2, col] = psi
                else:
                    new[2, col] = psi + moment / mp.mpf(joints[i].stiffness)
            if joints[i].is_pin:
                rows.append([new[5, col] for col in range(size)])  # no moment passes
                for col in range(size):
                    new[5, col] = 0
                new[2, 3 + pins.index(i)] = 1  # a free rotation
            state = new
        state = _transfer(link, theory, w2) * state
    last = arm.links[-1]
    mass, inertia = mp.mpf(last.tip_mass), mp.mpf(last.tip_inertia)
    for force, disp, body in ((3, 0, mass), (4, 1, mass), (5, 2, inertia)):
        rows.append([state[force, col] - w2 * body * state[disp, col] for col in range(size)])
    mat = mp.matrix(rows)
    for r in range(size):
        norm = mp.sqrt(sum(abs(mat[r, c]) ** 2 for c in range(size)))
        for c in range(size):
            mat[r, c] /= norm
    return mp.det(mat)


def _root_at(arm: Manipulator, theory: str, omega: float, dps: int) -> mp.mpf | None:
    with mp.workdps(dps):
        w = mp.mpf(omega)
        h = w * mp.mpf(10) ** -9
        for _ in range(8):
            a, b = w - h, w + h
            fa, fb = (shooting_determinant(arm, theory, x) for x in (a, b))
            if mp.sign(fa) != mp.sign(fb):
                f = lambda x: shooting_determinant(arm, theory, x)  # noqa: E731
                return mp.findroot(f, (a, b), solver="anderson", tol=mp.mpf(10) ** (10 - dps))
            h *= 10
    return None


def reference_root(arm: Manipulator, theory: str, omega: float) -> float:
    """The natural frequency next to ``omega`` (rad/s), to 1e-20 relative."""
    previous = None
    for dps in (50, 100, 200, 400):
        root = _root_at(arm, theory, omega, dps)
        if root is not None and previous is not None and abs(root / previous - 1) < 1e-20:
            return float(root)
        previous = root
    raise AssertionError(f"no reference root settles near {omega!r} rad/s")


# --------------------------------------------------------------------------------------------
# Arms
# --------------------------------------------------------------------------------------------


def _material(i: int) -> Material:
    e, rho, nu = MATERIALS[i]
    return Material(youngs_modulus=e, density=rho, poisson_ratio=nu)


def _link(length, material, section, tip_mass=0.0, tip_inertia=0.0) -> Link:
    kind, *dims = section
    sec = {"tube": Tube, "rect": Rectangle, "circle": Circle}[kind](*dims)
    return Link(
        length=length,
        material=_material(material),
        section=sec,
        tip_mass=tip_mass,
        tip_inertia=tip_inertia,
    )


def _arm(links, joints, name) -> Manipulator:
    return Manipulator(
        name=name,
        links=tuple(_link(*link) for link in links),
        joints=tuple(Joint(angle_deg=a, stiffness=k) for a, k in joints),
    )


def wire_arm(s: float = 1.0) -> Manipulator:
    """A 0.1 mm polymer wire carrying a 1441 kg body (on a steel block) through a
    5e-8 N m/rad shoulder spring and a pinned elbow, and its self-similar copies: lengths
    times s, masses times s, inertias times s^3, springs over s (the section kept), whose
    inextensible frequencies are the original's over s^2 (every term of the equations of
    docs/FORMULATION.md scales so: E I V'''' ~ s^-4, omega^2 rho S V ~ s^-4 omega^2, the body
    forces omega^2 M V ~ s^-3 omega^2 like the shear force E I V''' ~ s^-3, the moments
    k Psi ~ omega^2 J Psi ~ s^-2; the axial field is rigid, so its wave speed never enters).
    Found by a search over arms of that description; the issue's own arm is not recorded."""
    return _arm(
        [
            (0.14448642064761483 * s, 5, ("tube", 1e-4, 3.719297799004427e-05)),
            (
                0.38396962732377216 * s,
                0,
                ("rect", 0.1507962993876319, 0.08219057154470866),
                1441.0 * s,
                6.482637499035837 * s**3,
            ),
        ],
        [(179.48120063461346, 5e-8 / s), (-8.7505005291178, 0.0)],
        f"wire arm x{s:g}",
    )


def pinned_behind_a_block() -> Manipulator:
    """Six links: a nylon strip and a 0.13 mm steel tube before a stout steel block, then a
    pin (found by the fuzz of tests/analytic/test_fuzz.py)."""
    return _arm(
        [
            (0.1429483548858907, 5, ("rect", 0.0007558705386362395, 0.0001511741077272479)),
            (0.2556170360020719, 0, ("tube", 0.0001278164610463581, 3.890371632781782e-06)),
            (
                0.6373884245966149,
                0,
                ("rect", 0.19062017438859505, 0.08777338217465701),
                0.08318221308564845,
                0.0008498705011853904,
            ),
            (0.1, 0, ("rect", 0.02499045199811484, 0.01898483686964224)),
            (
                0.1,
                5,
                ("tube", 0.003163588968281871, 0.0011120488637932971),
                7.883996807426163e-07,
                9.292109921866024e-11,
            ),
            (
                0.7696136340726079,
                0,
                ("rect", 0.004903007012802937, 0.0017034830887353036),
                0.021798056961541582,
                0.0002492925898842916,
            ),
        ],
        [
            (-106.75592296191465, None),
            (-0.5, 3082911.606238905),
            (88.39850061622593, 0.0),
            (-165.02334723488096, 0.8207284459587229),
            (11.0, 57548829.92928582),
            (0.0, None),
        ],
        "pinned behind a block",
    )


def six_link_inextensible() -> Manipulator:
    """Six links, pins at the shoulder and the third joint, a 1206 kg body on a stout titanium
    block beside a 0.17 mm steel tube (found by the targeted fuzz of both methods on six-link
    inextensible arms, the issue's kind): the dynamic-stiffness root of mode 49 was 3.9e-7
    off (claimed 7e-12; the paper method and the reference agreed to 2e-16)."""
    return _arm(
        [
            (2.999897965813753, 5, ("tube", 0.06270237243740642, 0.017652305008096947)),
            (
                0.1,
                0,
                ("tube", 0.00016658174127868498, 5.443620981047214e-05),
                1.4429123861659228e-07,
                4.340675519393797e-14,
            ),
            (
                1.5086326813083988,
                2,
                ("rect", 1.0597706229258779, 0.3771581703270997),
                1205.890125370771,
                9.750681486390697e-12,
            ),
            (
                0.9265707733927329,
                1,
                ("tube", 0.23164269334818322, 0.06949280800445497),
                297.0810110249162,
                6.092843434234484,
            ),
            (0.186104826179685, 4, ("tube", 0.005207888166831769, 0.0009260693549571624)),
            (
                1.6482477592161697,
                0,
                ("rect", 0.00041206193980404245, 0.0008241238796080849),
                0.0146452992555599,
                0.0002689508677895976,
            ),
        ],
        [
            (-65.09589993093407, 0.0),
            (1.1, 1573972.2758714424),
            (90.21038479943951, 0.0),
            (-1.0364565566904975e-58, 0.01),
            (0.0, None),
            (0.0, None),
        ],
        "six-link inextensible",
    )


def test_the_methods_agree_on_a_six_link_inextensible_arm() -> None:
    arm = six_link_inextensible()
    ds = analytic.natural_modes(arm, theory="inextensible", modes=60)
    pa = analytic.natural_modes(arm, theory="inextensible", modes=60, method="paper")
    assert np.all(ds.omega[:2] == 0.0) and np.all(pa.omega[:2] == 0.0)
    both = np.array(ds.details["accuracy"]) + np.array(pa.details["accuracy"])
    gap = np.abs(ds.omega[2:] / pa.omega[2:] - 1.0)
    assert np.all(gap <= both[2:]), (int(np.argmax(gap - both[2:])) + 3, gap.max())


def three_link_euler_bernoulli() -> Manipulator:
    """A 0.17 mm polymer tube on a pinned shoulder carrying a 2.7 m steel tube and a carbon
    strip on a 4.3e5 N m/rad spring (found by the targeted fuzz of both methods on three-link
    Euler-Bernoulli arms): the band in which rounding decides the count around mode 33 is
    sporadic (it failed at 1e-10 but not at 1e-9, 1e-8, 1e-7), and the root, 4.3e-8 off, was
    stated to 3e-9 before the failing sign test was sampled at four steps a decade."""
    return _arm(
        [
            (
                0.2668289778607531,
                5,
                ("tube", 0.0001665037638748593, 4.995112916245779e-06),
                3.620422858241334e-08,
            ),
            (2.658242367324639, 0, ("tube", 0.030961316358200475, 0.0028361202278527763)),
            (0.9586996199342871, 3, ("rect", 0.004046118577604882, 0.008092237155209764)),
        ],
        [(25.157473286643267, 0.0), (-9.992206007193886, None), (0.0, 429726.079898311)],
        "three-link Euler-Bernoulli",
    )


def soft_springs_behind_a_stout_tube() -> Manipulator:
    """Five links: a stout carbon tube on a 1846 N m/rad shoulder, a 58 um polymer tube,
    a thin glass-fibre strip, then two titanium and carbon blocks on 0.01 N m/rad springs
    (found by the fuzz of tests/analytic/test_fuzz.py, long profile): mode 1 is at 7.1e-6
    rad/s. The paper method's root is 9.5e-9 off the reference; its probes say 3.3e-9 (the
    LU factorisation of its determinant moves the zero smoothly, so no sign test around
    the root sees it; the exact determinant of the same double entries has its zero 1e-16
    from the reference), its bound on the elimination's error 2.6e-7; the
    dynamic-stiffness root is 1e-13 off (stated 3e-13)."""
    return _arm(
        [
            (2.999897965813753, 3, ("tube", 0.5265251967435198, 0.1755083989145066)),
            (0.1, 5, ("tube", 5.7512260359724124e-05, 7.549683521023461e-06)),
            (
                2.5744855072231756,
                4,
                ("rect", 0.004292779000022316, 0.0015813912881405385),
                0.01914560618079374,
            ),
            (1.849320399316872, 2, ("rect", 0.017544546378569722, 0.035089092757139444)),
            (1.0054274689815619, 3, ("rect", 0.08649845625721268, 0.028558032365962147)),
        ],
        [
            (0.0, 1846.7630846712964),
            (105.19135691390318, 22881643.47239171),
            (-1e-05, 483804672987.9954),
            (-179.0, 0.01),
            (143.50529987842407, 0.01),
        ],
        "soft springs behind a stout tube",
    )


def strip_between_a_plate_and_a_bar(shoulder: float) -> Manipulator:
    """Three links: a 0.1 m titanium plate, a 0.2 x 0.3 mm titanium strip and a 2.4 m nylon
    bar carrying a 26 kg body, both elbows pinned, the shoulder on a spring of ``shoulder``
    N m/rad (drawn by the long profile of tests/analytic/test_fuzz.py's agreement test, with
    0.01 and 2.0e6). Inextensible, 52 modes: the dynamic-stiffness root of mode 34 (0.01) was
    2.6e-10 off, stated 1.6e-10; of mode 21 (2.0e6) 2.5e-11, stated 1.1e-11: the count,
    factored link by link, is noise over 1e-9 and 1e-10 of those roots, which the probes
    sampled too sparsely to see."""
    return _arm(
        [
            (
                0.1,
                2,
                ("rect", 0.05051918753215537, 0.010103837506431073),
                0.16185649214330913,
                3.4073149767642214e-05,
            ),
            (0.28882387166935797, 2, ("rect", 0.00020920882586541884, 0.0003449473336280081)),
            (
                2.3772014320738273,
                4,
                ("rect", 0.013150559792418809, 0.01492101572956009),
                25.854610313936636,
                1.461066431512356e-14,
            ),
        ],
        [(-164.26782963333542, shoulder), (-151.88722854132547, 0.0), (0.0, 0.0)],
        f"strip between a plate and a bar, shoulder {shoulder:g} N m/rad",
    )


def strip_carrying_a_block() -> Manipulator:
    """Two links: a 0.5 x 0.4 mm carbon strip on a pinned shoulder carrying a 3 m titanium
    block (0.40 x 0.32 m) through an 8.7e9 N m/rad elbow (drawn by the long profile of
    tests/analytic/test_fuzz.py's agreement test). Euler-Bernoulli, 54 modes: the
    dynamic-stiffness root of mode 18 was 1.5e-9 off, stated 6.8e-11 (the count is noise
    over 5e-9 of the root; the assembled matrix's f is clean, but the bracket is the
    count's)."""
    return _arm(
        [
            (
                0.22563811594094735,
                3,
                ("rect", 0.0005186357938484177, 0.0003567719391393558),
                1.6639223716845316e-07,
                3.118630762941723e-14,
            ),
            (
                2.999999999999999,
                2,
                ("rect", 0.40472355277155725, 0.319835910760387),
                6.698133658449853,
                0.09224301666959184,
            ),
        ],
        [(-12.038243530814412, 0.0), (-3.2801900973301864e-251, 8665019191.926186)],
        "strip carrying a block",
    )


def short_link_arm(middle: float) -> Manipulator:
    """Three steel links of 20 x 10 mm section, the middle one ``middle`` m long."""
    steel = 0
    sec = ("rect", 0.02, 0.01)
    return _arm(
        [(0.5, steel, sec, 0.5, 1e-3), (middle, steel, sec), (0.5, steel, sec, 0.2, 1e-4)],
        [(0.0, None), (30.0, None), (30.0, None)],
        f"middle link {middle:g} m",
    )


# --------------------------------------------------------------------------------------------
# The stated accuracy against the reference
# --------------------------------------------------------------------------------------------

#: (arm, theory, modes asked, modes checked against the reference (1-based), method).
CHECKED = [
    # before the series condensation of a pin (analytic.dynamic_stiffness.chain.condense_joint) the
    # dynamic-stiffness root of mode 7 was 3.6e-4 off, mode 3 8e-9 (claimed 1e-11)
    (wire_arm, "inextensible", 52, (3, 7), "dynamic-stiffness"),
    (wire_arm, "inextensible", 52, (3, 7), "paper"),
    # 5e-8 off on mode 18 (claimed 5e-12), for the same reason
    (pinned_behind_a_block, "timoshenko", 20, (18,), "dynamic-stiffness"),
    # 4.3e-8 off on mode 33, stated 3e-9 (a sporadic band of failing counts)
    (three_link_euler_bernoulli, "euler-bernoulli", 58, (33,), "dynamic-stiffness"),
    (soft_springs_behind_a_stout_tube, "timoshenko", 3, (1,), "dynamic-stiffness"),
    # 9.5e-9 off, stated 3.3e-9 by the probes, before the elimination's own error was bounded
    # (analytic.paper.roots._elimination_error: 2.6e-7)
    (soft_springs_behind_a_stout_tube, "timoshenko", 3, (1,), "paper"),
    # under-stated before the factorisation's error was bounded by perturbation
    # (analytic.dynamic_stiffness.roots._factorisation_error)
    (
        lambda: strip_between_a_plate_and_a_bar(0.010000000000003225),
        "inextensible",
        52,
        (34,),
        "dynamic-stiffness",
    ),
    (
        lambda: strip_between_a_plate_and_a_bar(1997741.3023598318),
        "inextensible",
        52,
        (21,),
        "dynamic-stiffness",
    ),
    (strip_carrying_a_block, "euler-bernoulli", 54, (18,), "dynamic-stiffness"),
]


@pytest.mark.parametrize(
    "make, theory, modes, checked, method",
    CHECKED,
    ids=[
        "wire-ds",
        "wire-paper",
        "block-ds",
        "three-link-eb-ds",
        "soft-springs-ds",
        "soft-springs-paper",
        "strip-soft-shoulder-ds",
        "strip-stiff-shoulder-ds",
        "strip-carrying-a-block-ds",
    ],
)
def test_stated_accuracy_bounds_the_true_error(make, theory, modes, checked, method) -> None:
    arm = make()
    found = analytic.natural_modes(arm, theory=theory, modes=modes, method=method)
    stated = np.array(found.details["accuracy"])
    for k in checked:
        true = reference_root(arm, theory, float(found.omega[k - 1]))
        error = abs(found.omega[k - 1] / true - 1.0)
        assert error <= STATED_MARGIN * stated[k - 1], (method, k, error, stated[k - 1])


def test_self_similar_copies_agree_to_their_stated_accuracy() -> None:
    """The wire arm and its copies x1/2 and x4 (exact in binary), and the arm asked for 40
    and 52 modes: before the fix the roots moved by up to 3.6e-4."""
    theory = "inextensible"
    base = analytic.natural_modes(wire_arm(), theory=theory, modes=52)
    acc = np.array(base.details["accuracy"])
    assert base.omega[0] == 0.0  # the pinned elbow
    for s in (0.5, 4.0):
        copy = analytic.natural_modes(wire_arm(s), theory=theory, modes=52)
        both = acc + np.array(copy.details["accuracy"])
        rel = np.abs(copy.omega[1:] * s * s / base.omega[1:] - 1.0)
        assert np.all(rel <= both[1:]), (s, rel.max())
    for modes in (40,):
        other = analytic.natural_modes(wire_arm(), theory=theory, modes=modes)
        k = min(modes, 52)
        both = acc[:k] + np.array(other.details["accuracy"])[:k]
        rel = np.abs(other.omega[1:k] / base.omega[1:k] - 1.0)
        assert np.all(rel <= both[1:]), (modes, rel.max())


#: On the bundled (well-conditioned) arms the paper method's probes must read at most this
#: fraction of the default rtol, so that no machine's rounding tips a statement over it: they
#: measure 4e-16 to 2.2e-14 once each root is refined far below rtol
#: (analytic.paper.roots.REFINE_MARGIN); refined only to rtol itself they read up to 7e-13
#: here (the secant's distance from a root that is itself up to 1e-12 off) and 1.2-1.8e-12,
#: an AccuracyWarning, on another machine.
QUIET_MARGIN = 0.1

#: The dynamic-stiffness method's stated accuracy on the bundled arms must stay below this
#: fraction of the default rtol: 7.8e-14 at most (three_link_industrial, Euler-Bernoulli,
#: mode 3, the probes), 2.5 times below it. Before its roots were refined again on the
#: link-by-link factorisation where the assembled matrix's LU was the noisier
#: (analytic.dynamic_stiffness.roots._bounded), mode 9 of the inextensible three_link_industrial
#: was 9.9e-14 off (mpmath) and stated 2.9e-13.
DS_QUIET_MARGIN = 0.2


@pytest.mark.parametrize("method", ["paper", "dynamic-stiffness"])
def test_well_conditioned_bundled_arms_give_no_accuracy_warning(method) -> None:
    """Every bundled case under every theory, 10 modes at the default rtol (what
    ``flexmodes solve --method ...`` asks): no AccuracyWarning, the stated accuracy meets
    rtol, and the paper method's probes, the dynamic-stiffness method's statement, read well
    below it."""
    from flexmodes import load_case
    from validation.bundled import case_names, case_path

    rtol = analytic.DEFAULT_RTOL
    for name in case_names():
        arm = load_case(case_path(name))
        for theory in ("timoshenko", "euler-bernoulli", "inextensible"):
            with warnings.catch_warnings():
                warnings.simplefilter("error", AccuracyWarning)
                result = analytic.solve(arm, theory=theory, modes=10, method=method)
            assert result.accuracy.met, (name, theory)
            assert np.all(result.accuracy.frequency_error <= rtol), (name, theory)
            if method == "paper":
                found = analytic.natural_modes(arm, theory=theory, modes=10, method=method)
                probed = max(found.details["probed_accuracy"])
                assert probed <= QUIET_MARGIN * rtol, (name, theory, probed)
            else:
                stated = float(np.max(result.accuracy.frequency_error))
                assert stated <= DS_QUIET_MARGIN * rtol, (name, theory, stated)


def test_an_unreachable_rtol_is_a_warning_naming_the_modes() -> None:
    """Asked for 1e-15, below the rounding level of the determinant, the solver says which
    modes it could not resolve that far instead of claiming it."""
    arm = wire_arm()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = analytic.solve(arm, theory="inextensible", modes=12, rtol=1e-15)
    issued = [w for w in caught if issubclass(w.category, AccuracyWarning)]
    assert len(issued) == 1
    warning = issued[0].message
    error = result.accuracy.frequency_error
    assert warning.modes == tuple(int(k) + 1 for k in np.flatnonzero(error > 1e-15))
    assert result.accuracy.warnings == (str(warning),)
    assert not result.accuracy.met
    assert result.accuracy.promised == 1e-15
    assert error[0] == 0.0  # the rigid-body mode is exact


def test_the_default_rtol_is_met_without_warnings_on_a_case() -> None:
    from pathlib import Path

    from flexmodes import load_case

    arm = load_case(Path(__file__).resolve().parents[2] / "cases" / "two_link_paper.toml")
    for method in analytic.METHODS:
        with warnings.catch_warnings():
            warnings.simplefilter("error", AccuracyWarning)
            result = analytic.solve(arm, modes=20, method=method)
        assert result.accuracy.met
        assert np.all(result.accuracy.frequency_error <= analytic.DEFAULT_RTOL)
        doc = result.accuracy.to_dict()
        assert doc["backward_error"] is None and doc["warnings"] == []


# --------------------------------------------------------------------------------------------
# Mechanisms
# --------------------------------------------------------------------------------------------


def four_pins() -> Manipulator:
    """A four-link arm pinned at the shoulder and every elbow (a free four-bar chain, no
    spring anywhere): four rigid-body modes."""
    links = [
        (0.8, 1, ("rect", 0.03, 0.02), 1.0, 0.01),
        (0.6, 0, ("tube", 0.03, 0.003), 0.5, 0.002),
        (0.5, 3, ("rect", 0.02, 0.01), 0.2, 0.001),
        (0.4, 1, ("rect", 0.02, 0.015), 0.1, 0.0005),
    ]
    return _arm(links, [(0.0, 0.0), (30.0, 0.0), (-60.0, 0.0), (90.0, 0.0)], "four pins")


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_both_methods_return_every_rigid_body_mode_of_a_mechanism(theory: str) -> None:
    """Before the lower bound accepted a longer secant step (analytic.paper.roots) the
    paper method refused such arms: 'no lower bound on the lowest natural frequency was
    found'. The count of the dynamic-stiffness method starts at the mobility."""
    arm = four_pins()
    modes = 12
    ds = analytic.natural_modes(arm, theory=theory, modes=modes)
    pa = analytic.natural_modes(arm, theory=theory, modes=modes, method="paper")
    for found in (ds, pa):
        assert np.all(found.omega[:4] == 0.0) and np.all(found.omega[4:] > 0.0)
    both = np.array(ds.details["accuracy"]) + np.array(pa.details["accuracy"])
    assert np.all(np.abs(ds.omega[4:] / pa.omega[4:] - 1.0) <= both[4:])
    # J counts the rigid-body modes below any positive frequency
    first = ds.omega[4]
    assert count(arm, theory, np.array([1e-6 * first]))[0] == 4
    assert count(arm, theory, np.array([0.5 * (first + ds.omega[5])]))[0] == 5


def test_a_pin_passes_no_moment_to_the_link_before_it() -> None:
    """The condensation of an outer part through a pin: its rotation row and column are
    exactly zero (a heavy body beyond the pin left eps times its rotational inertia there,
    a spurious moment stiffness on the slender link before it)."""
    rng = np.random.default_rng(7)
    a = rng.standard_normal((5, 3, 3)) * np.array([1.0, 1.0, 1e7])
    z = a + np.swapaxes(a, 1, 2)
    out = condense_joint(z, z[:, 2, 2] + 0.0, 0.0)
    assert np.all(out[:, 2, :] == 0.0) and np.all(out[:, :, 2] == 0.0)
    # a spring: the Schur complement z - z_psi z_psi^T / (z_psi_psi + k)
    k = 3.0
    out = condense_joint(z, z[:, 2, 2] + k, k)
    zp = z[:, :, 2]
    expect = z - zp[:, :, None] * zp[:, None, :] / (z[:, 2, 2] + k)[:, None, None]
    np.testing.assert_allclose(out, expect, rtol=1e-9, atol=1e-9 * np.abs(z).max())


# --------------------------------------------------------------------------------------------
# Degenerate geometry
# --------------------------------------------------------------------------------------------


def test_a_link_far_shorter_than_its_depth_has_no_clamped_clamped_mode_below_it() -> None:
    """A 1e-8 m link 10 mm deep (Timoshenko, shear parameter 2e11): its end-rotation
    determinant on (Psi0, PsiL) cancels to 12 / phi = 5e-11 of its terms, and its count came
    out -1 at every frequency, which hid a natural frequency of the arm."""
    link = short_link_arm(1e-8).links[1]
    omega = np.geomspace(1.0, 1e5, 40)
    np.testing.assert_array_equal(member_j0(link, "timoshenko", omega), 0)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
def test_a_very_short_middle_link_misses_no_mode(theory: str) -> None:
    """A middle link 1e-8 m long and 10 mm deep. The dynamic-stiffness method returned the
    Timoshenko arm's modes 2, 3, 4 as its first three; the paper method refused the
    Euler-Bernoulli and inextensible arms (no lower bound: the link makes the characteristic
    matrix's condition 1e13 at every frequency) and was 4e-12 off on the Timoshenko arm
    while claiming 1e-12. Now the count holds between the roots, the dynamic-stiffness roots
    agree with the reference to their stated accuracy, and the paper method solves the
    Euler-Bernoulli arms (agreeing with the other method to their stated accuracies) and
    refuses the Timoshenko one with the reason."""
    arm = short_link_arm(1e-8)
    ds = analytic.natural_modes(arm, theory=theory, modes=4)
    stated = np.array(ds.details["accuracy"])
    mids = np.r_[0.5 * ds.omega[0], 0.5 * (ds.omega[:-1] + ds.omega[1:])]
    np.testing.assert_array_equal(count(arm, theory, mids), np.arange(4))
    for k in range(4):
        true = reference_root(arm, theory, float(ds.omega[k]))
        assert abs(ds.omega[k] / true - 1.0) <= stated[k], (k, stated[k])
    if theory == "timoshenko":
        with pytest.raises(SolverError, match=r"link 2 is so short .*shear parameter"):
            analytic.natural_modes(arm, theory=theory, modes=4, method="paper")
    else:
        pa = analytic.natural_modes(arm, theory=theory, modes=4, method="paper")
        both = stated + np.array(pa.details["accuracy"])
        assert np.all(np.abs(ds.omega / pa.omega - 1.0) <= both)
    # the limit of a vanishing link: a 60 degree elbow (a link 2e-8 of the others' length
    # moves the first frequency by about that much)
    kink = replace(arm, links=(arm.links[0], arm.links[2]), joints=(arm.joints[0], Joint(60.0)))
    limit = analytic.natural_modes(kink, theory=theory, modes=1).omega[0]
    assert abs(ds.omega[0] / limit - 1.0) < 1e-6


def test_a_link_too_short_for_the_dynamic_stiffness_method_is_refused() -> None:
    """1e-12 m and 10 mm deep: the factorisation broke down with numpy's LinAlgError."""
    with pytest.raises(SolverError, match=r"link 2 .* exceeds 1e\+18"):
        analytic.natural_modes(short_link_arm(1e-12), theory="timoshenko", modes=2)


# --------------------------------------------------------------------------------------------
# Other arms the fuzz failed on
# --------------------------------------------------------------------------------------------


def singular_pivot_arm() -> Manipulator:
    """Four links (a polymer tube, a titanium tube, an aluminium strip, a titanium tube), a
    stiff shoulder spring and a soft third joint: at a trial frequency of the count one
    link's pivot was exactly singular to LU, and numpy's LinAlgError came out of the solver
    (asking 40 modes or more)."""
    return _arm(
        [
            (
                0.1786095311640398,
                5,
                ("tube", 0.0008170020492104063, 0.00036765092214468284),
                1.0196912280472031e-07,
                1.2978553736637972e-10,
            ),
            (
                2.438158191898102,
                2,
                ("tube", 0.03719335768409108, 0.003718895191154292),
                0.010863616973692461,
                0.0017914671541523564,
            ),
            (0.1, 1, ("rect", 8.646627589642715e-05, 0.0001729325517928543)),
            (
                0.1,
                2,
                ("tube", 0.025, 0.002196830344347635),
                0.00013909949896063648,
                1.483438436906507e-08,
            ),
        ],
        [
            (170.90025798213873, 511732998226.65576),
            (18.32060938006768, None),
            (-5.065363458061642e-285, 0.1730935737999969),
            (80.76452890338663, None),
        ],
        "singular pivot",
    )


def stout_beside_slender() -> Manipulator:
    """Five links, a pinned last joint, a 1.7 m wide polymer block beside 0.1 m links: the
    paper method found no lower bound (before its three-point secant), then refused the
    null space at 0 Hz (its second singular value 1.6e-13 against 1e-16)."""
    return _arm(
        [
            (
                0.10000000000000005,
                4,
                ("rect", 0.00038248123089148014, 0.00011587698706670859),
                0.0001994190502687618,
                1.1539417253767049e-147,
            ),
            (0.1, 1, ("tube", 0.02186122719563144, 0.0009510737240843275)),
            (
                2.154560687233281,
                4,
                ("tube", 0.0034821630027236095, 0.0015669733512256243),
                0.002641403367835564,
                0.0002076096005733849,
            ),
            (1.8118296871894266, 5, ("rect", 1.7263222085458794, 0.45295742179735665)),
            (
                0.10003401775854426,
                1,
                ("tube", 0.025008504439636065, 0.010830183253789672),
                1.3303348258640793,
                9.696232635289518e-06,
            ),
        ],
        [
            (1e-09, 0.01),
            (179.2007705260363, 2659.197725776175),
            (-114.90195566877784, 129.9740380482917),
            (-0.2009339483359362, None),
            (-98.03411042105064, 0.0),
        ],
        "stout beside slender",
    )


def soft_mode_beside_the_pin() -> Manipulator:
    """Five links, a pinned second joint: three sub-millimetre links (glass fibre, polymer,
    carbon) carrying a 0.41 m aluminium tube with a 5.5 kg body and a titanium block (found
    by the fuzz of tests/analytic/test_fuzz.py). Its first elastic mode, 1.8e-4 rad/s, lies
    so far below the links' own frequencies that at 0 Hz the paper method's second singular
    value (2.3e-14) is only 32 times its null one (7.3e-16): no clean null space."""
    return _arm(
        [
            (
                0.20683194915544934,
                4,
                ("rect", 0.000695044982025736, 0.0008229242897019801),
                1.6562216366568143e-07,
                1.3479126502676323e-12,
            ),
            (
                0.15555580519674067,
                5,
                ("rect", 0.00038666323088315643, 0.0001500501133722945),
                9.927687811354845e-09,
                3.3621649372941567e-12,
            ),
            (
                0.10000000034011974,
                3,
                ("rect", 6.044845727028223e-05, 7.776407241806632e-05),
                1.4581373994468278e-08,
                2.650756727898138e-12,
            ),
            (
                1.6446191481172143,
                1,
                ("tube", 0.4111547870293036, 0.13705159567643452),
                5.53317018369141,
                1.4965964571751138e-07,
            ),
            (1.4920487183665478, 2, ("rect", 0.18650608979581848, 0.37301217959163696)),
        ],
        [
            (-6.0357959566185556e-127, None),
            (-2.8032560244706614e-85, 0.0),
            (133.63088577690962, None),
            (-76.89060615314338, None),
            (-2.325595663359994e-190, None),
        ],
        "soft mode beside the pin",
    )


def test_a_soft_mode_beside_the_rigid_body_mode_is_solved_by_both_methods() -> None:
    """The paper method once refused this arm (its null space at 0 Hz, from the singular
    values, was not clean); it now takes the rigid-body modes from the kinematics
    (analytic.paper.matrix.rigid_body_coefficients), finds the soft mode as an ordinary root and
    agrees with the dynamic-stiffness method, whose count knows the pin."""
    arm = soft_mode_beside_the_pin()
    theory = "euler-bernoulli"
    ds = analytic.natural_modes(arm, theory=theory, modes=3)
    pa = analytic.natural_modes(arm, theory=theory, modes=3, method="paper")
    assert ds.omega[0] == 0.0 and pa.omega[0] == 0.0
    assert 0.0 < pa.omega[1] < 1e-3
    both = np.array(ds.details["accuracy"]) + np.array(pa.details["accuracy"])
    gap = np.abs(ds.omega[1:] / pa.omega[1:] - 1.0)
    assert np.all(gap <= both[1:]), gap
    assert pa.details["residuals"][0] <= RIGID_RESIDUAL


def soft_modes_beside_the_pin_family(count: int) -> list[tuple[Manipulator, str]]:
    """``count`` arms around soft_mode_beside_the_pin, seeded: every link's length times
    U(0.5, 2) and body mass times 10^U(-1, 1), every unpinned elbow at U(-170, 170) degrees,
    the theories in turn. Of the first six the paper method refused four ("rigid-body null
    space at 0 Hz is not 1-dimensional") and one more (inextensible, two elastic modes at
    3.6e-4 and 6.0e-4 rad/s beside the pin's) found no lower bound: its secants disagreed
    by their truncation, which was taken for rounding, and the step was raised past the
    roots. Of 60 such arms the paper method refused 54 before; now none, and all 60 agree
    with the dynamic-stiffness method to the two methods' stated accuracies (worst 3.4e-10)."""
    base = soft_mode_beside_the_pin()
    rng = np.random.default_rng(20261220)
    theories = ("timoshenko", "euler-bernoulli", "inextensible")
    out = []
    for k in range(count):
        links = tuple(
            replace(
                link,
                length=link.length * float(rng.uniform(0.5, 2.0)),
                tip_mass=link.tip_mass * float(10 ** rng.uniform(-1.0, 1.0)),
            )
            for link in base.links
        )
        joints = (
            base.joints[0],
            *(
                j if j.is_pin else replace(j, angle_deg=float(rng.uniform(-170.0, 170.0)))
                for j in base.joints[1:]
            ),
        )
        out.append((replace(base, links=links, joints=joints), theories[k % 3]))
    return out


@pytest.mark.parametrize("index", range(6))
def test_soft_modes_beside_a_pin_are_solved_by_both_methods(index: int) -> None:
    arm, theory = soft_modes_beside_the_pin_family(6)[index]
    ds = analytic.natural_modes(arm, theory=theory, modes=4)
    pa = analytic.natural_modes(arm, theory=theory, modes=4, method="paper")
    assert ds.omega[0] == 0.0 and pa.omega[0] == 0.0
    assert np.all(pa.omega[1:] > 0.0)
    both = np.array(ds.details["accuracy"]) + np.array(pa.details["accuracy"])
    gap = np.abs(ds.omega[1:] / pa.omega[1:] - 1.0)
    assert np.all(gap <= both[1:]), (gap, both)
    assert pa.details["residuals"][0] <= RIGID_RESIDUAL
    assert pa.details["lowest_root_bound_rad_s"] <= pa.omega[1]


@pytest.mark.parametrize(
    "make, theory, modes",
    [(singular_pivot_arm, "euler-bernoulli", 40), (stout_beside_slender, "timoshenko", 10)],
    ids=["singular-pivot", "stout-beside-slender"],
)
def test_the_methods_agree_on_arms_they_once_refused(make, theory, modes) -> None:
    arm = make()
    ds = analytic.natural_modes(arm, theory=theory, modes=modes)
    pa = analytic.natural_modes(arm, theory=theory, modes=modes, method="paper")
    pins = arm.n_pins
    assert np.all(ds.omega[:pins] == 0.0) and np.all(pa.omega[:pins] == 0.0)
    both = np.array(ds.details["accuracy"]) + np.array(pa.details["accuracy"])
    gap = np.abs(ds.omega[pins:] / pa.omega[pins:] - 1.0)
    assert np.all(gap <= both[pins:]), (int(np.argmax(gap - both[pins:])) + pins + 1, gap.max())
