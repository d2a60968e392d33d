"""The shared model: section properties, Cowper's shear coefficients, immutability, stations."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexmodes.model import (
    Box,
    Circle,
    Custom,
    Joint,
    Link,
    Manipulator,
    Material,
    Rectangle,
    Tube,
    cowper_box,
    cowper_circle,
    cowper_rectangle,
    cowper_tube,
    reduce_deg,
    stations,
)

ALU = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)

#: Closed-form section properties are evaluated in a few flops.
EXACT = 1e-14


def test_rectangle_properties() -> None:
    s = Rectangle(width=0.05, thickness=0.004)
    assert s.area == pytest.approx(0.05 * 0.004, rel=EXACT)
    assert s.second_moment == pytest.approx(0.05 * 0.004**3 / 12, rel=EXACT)


def test_box_is_outer_minus_inner_rectangle() -> None:
    s = Box(width=0.08, thickness=0.12, wall=0.005)
    outer, inner = Rectangle(width=0.08, thickness=0.12), Rectangle(width=0.07, thickness=0.11)
    assert s.area == pytest.approx(outer.area - inner.area, rel=EXACT)
    assert s.second_moment == pytest.approx(outer.second_moment - inner.second_moment, rel=EXACT)


def test_circle_and_tube() -> None:
    d, t = 0.03, 0.002
    assert Circle(diameter=d).area == pytest.approx(math.pi * d**2 / 4, rel=EXACT)
    assert Circle(diameter=d).second_moment == pytest.approx(math.pi * d**4 / 64, rel=EXACT)
    tube = Tube(diameter=d, wall=t)
    di = d - 2 * t
    assert tube.area == pytest.approx(math.pi * (d**2 - di**2) / 4, rel=EXACT)
    assert tube.second_moment == pytest.approx(math.pi * (d**4 - di**4) / 64, rel=EXACT)


@pytest.mark.parametrize("nu", [-0.5, 0.0, 0.25, 0.3, 0.33, 0.49])
def test_cowper_box_limits(nu: float) -> None:
    """Cowper (1966), J. Appl. Mech. 33, Table 1: the thin-walled box formula reduces to the
    thin square tube 20(1+nu)/(48+39nu) at m = n = 1 and to the rectangle 10(1+nu)/(12+11nu)
    as m -> 0 (flanges vanish; n = b/h -> 0 with them)."""
    assert cowper_box(nu, m=1.0, n=1.0) == pytest.approx(20 * (1 + nu) / (48 + 39 * nu), rel=EXACT)
    # the correction is O(m), so m = 1e-9 must agree to ~1e-8
    assert cowper_box(nu, m=1e-9, n=1e-9) == pytest.approx(cowper_rectangle(nu), rel=1e-8)


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.49])
def test_cowper_tube_limits(nu: float) -> None:
    """Cowper (1966): hollow circle -> solid circle 6(1+nu)/(7+6nu) at m = 0 and the thin tube
    2(1+nu)/(4+3nu) at m = 1 (FORMULATION.md reference values)."""
    assert cowper_tube(nu, 0.0) == pytest.approx(cowper_circle(nu), rel=EXACT)
    assert cowper_tube(nu, 1.0) == pytest.approx(2 * (1 + nu) / (4 + 3 * nu), rel=EXACT)


def test_shear_coefficient_precedence() -> None:
    sec = Box(width=0.08, thickness=0.12, wall=0.005)
    link = Link(length=1.2, material=ALU, section=sec)
    b, h = 0.08 - 0.005, 0.12 - 0.005  # centre-line dimensions
    assert link.k == pytest.approx(cowper_box(0.33, m=b / h, n=b / h), rel=EXACT)
    assert (
        Link(
            length=1.0,
            material=ALU,
            section=Rectangle(width=0.1, thickness=0.1, shear_coefficient=0.8),
        ).k
        == 0.8
    )
    assert (
        Link(
            length=1.0,
            material=ALU,
            section=Rectangle(width=0.1, thickness=0.1, shear_coefficient=0.8),
            shear_coefficient=0.7,
        ).k
        == 0.7
    )
    custom = Link(length=1.0, material=ALU, section=Custom(area=1e-4, second_moment=1e-9))
    assert not custom.has_shear_coefficient
    with pytest.raises(ValueError, match="shear_coefficient"):
        _ = custom.k


def test_derived_link_properties() -> None:
    link = Link(
        length=0.5, material=ALU, section=Rectangle(width=0.05, thickness=0.01), tip_mass=1.0
    )
    s, i = 0.05 * 0.01, 0.05 * 0.01**3 / 12
    assert link.rhoS == pytest.approx(2700 * s, rel=EXACT)
    assert link.rhoI == pytest.approx(2700 * i, rel=EXACT)
    assert link.G == pytest.approx(70e9 / (2 * 1.33), rel=EXACT)
    assert link.kGS == pytest.approx(cowper_rectangle(0.33) * link.G * s, rel=EXACT)
    assert link.slenderness == pytest.approx(50.0, rel=EXACT)
    assert link.cutoff_omega == pytest.approx(math.sqrt(link.kGS / link.rhoI), rel=EXACT)


def test_material_from_shear_modulus() -> None:
    m = Material(youngs_modulus=200e9, density=7800.0, shear_modulus=80e9)
    assert m.nu == pytest.approx(0.25, rel=EXACT)
    assert m.G == 80e9


@pytest.mark.parametrize(
    "make",
    [
        lambda: Material(youngs_modulus=-1.0, density=1.0, poisson_ratio=0.3),
        lambda: Material(youngs_modulus=1.0, density=1.0),
        lambda: Material(youngs_modulus=1.0, density=1.0, poisson_ratio=0.3, shear_modulus=1.0),
        lambda: Material(youngs_modulus=1.0, density=1.0, poisson_ratio=0.5),
        lambda: Rectangle(width=0.0, thickness=1.0),
        lambda: Box(width=0.1, thickness=0.1, wall=0.05),
        lambda: Tube(diameter=0.1, wall=0.06),
        lambda: Joint(stiffness=-1.0),
        lambda: Joint(angle_deg=math.nan),
        lambda: Joint(angle_deg=math.inf),
        lambda: Joint(angle_deg=True),
        lambda: Link(length=1.0, material=ALU, section=Circle(diameter=0.1), tip_mass=-1.0),
        lambda: Manipulator(name="x", links=(), joints=()),
    ],
)
def test_model_refuses_nonphysical_values(make) -> None:
    with pytest.raises(ValueError):
        make()


def _arm() -> Manipulator:
    link = Link(length=1.0, material=ALU, section=Rectangle(width=0.05, thickness=0.01))
    return Manipulator(
        name="arm",
        links=(link, link, link),
        joints=(Joint(), Joint(angle_deg=90.0), Joint(angle_deg=-45.0)),
    )


def test_posture_change_is_a_new_object() -> None:
    arm = _arm()
    moved = arm.with_angles([30.0, 60.0])
    assert arm.angles_deg == (0.0, 90.0, -45.0)
    assert moved.angles_deg == (0.0, 30.0, 60.0)
    stiff = arm.with_joint_stiffness(2, 1e4)
    assert arm.joints[1].is_rigid and stiff.joints[1].stiffness == 1e4
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm.name = "other"  # type: ignore[misc]
    with pytest.raises(ValueError, match="expected 2 values"):
        arm.with_angles([1.0])


def test_joint_positions_and_stations() -> None:
    arm = _arm()
    pos = arm.joint_positions
    expected = np.array([[0, 0], [1, 0], [1, 1], [1 + math.sqrt(0.5), 1 + math.sqrt(0.5)]])
    np.testing.assert_allclose(pos, expected, atol=1e-15)
    st = stations(arm)
    assert st.points.shape == (63, 2) and list(np.unique(st.link)) == [1, 2, 3]
    np.testing.assert_allclose(st.points[[0, 20, 21, 41, 62]], pos[[0, 1, 1, 2, 3]], atol=1e-15)
    # a unit axial displacement of link 2 (pointing +Y) is a global +Y displacement
    u = np.zeros((3, 21))
    u[1] = 1.0
    g = st.to_global(u, np.zeros((3, 21)))
    np.testing.assert_allclose(g[21:42], np.tile([0.0, 1.0], (21, 1)), atol=1e-15)


def test_thickening_scales_in_plane_thickness_only() -> None:
    arm = _arm().thickened(10.0)
    assert arm.links[0].section.thickness == pytest.approx(0.1)
    assert arm.links[0].section.width == 0.05
    assert arm.links[0].tip_mass == 0.0


# 1e20 = 277777777777777777 * 360 + 280 in exact integer arithmetic (1e20 = 2^20 5^20 is a
# double), so 1e20 degrees is the posture of exactly 280 degrees
HUGE_ANGLE, ITS_RESIDUE = 1e20, 280.0


def test_the_huge_angle_of_the_test_is_what_it_claims() -> None:
    assert int(HUGE_ANGLE) == 10**20
    assert 10**20 % 360 == int(ITS_RESIDUE)


@pytest.mark.parametrize(
    ("given", "stored"),
    [
        (HUGE_ANGLE, ITS_RESIDUE),
        (-HUGE_ANGLE, -ITS_RESIDUE),
        (370.0, 10.0),
        (-90.0, -90.0),  # the sign is kept: -90 and 270 stay as written
        (270.0, 270.0),
        (720.0, 0.0),
        (-360.0, 0.0),
        (45.5, 45.5),
        (2.0**60 + 0.0, float(2**60 % 360)),
    ],
)
def test_joint_angles_are_reduced_modulo_360_exactly(given: float, stored: float) -> None:
    joint = Joint(angle_deg=given)
    assert joint.angle_deg == stored
    assert math.copysign(1.0, joint.angle_deg) == (1.0 if stored >= 0 else -1.0)  # no -0.0
    assert joint.angle == math.radians(stored)
    assert reduce_deg(given) == stored


def test_a_huge_angle_gives_the_posture_of_its_residue() -> None:
    arm = _arm()
    huge = arm.with_angles([HUGE_ANGLE, 45.0])
    plain = arm.with_angles([ITS_RESIDUE, 45.0])
    assert huge == plain
    np.testing.assert_array_equal(huge.absolute_angles, plain.absolute_angles)
    np.testing.assert_array_equal(stations(huge).points, stations(plain).points)


def test_absolute_angles_are_reduced_before_radians() -> None:
    """Four quarter turns make a full turn: phi_4 is 0 degrees, so its sine is exactly 0 (not
    sin(2 pi) = -2.4e-16)."""
    link = _arm().links[0]
    arm = Manipulator(name="square", links=(link,) * 4, joints=(Joint(90.0),) + (Joint(90.0),) * 3)
    assert list(arm.absolute_angles_deg) == [90.0, 180.0, 270.0, 0.0]
    assert np.sin(arm.absolute_angles[3]) == 0.0


def test_the_angle_count_message_reads_for_people() -> None:
    two = Manipulator(name="two", links=_arm().links[:2], joints=_arm().joints[:2])
    with pytest.raises(ValueError, match=r"expected 1 value \(theta_2\), got 2"):
        two.with_angles([1.0, 2.0])
    with pytest.raises(ValueError, match=r"expected 2 values \(theta_2, theta_3\), got 1"):
        _arm().with_angles([1.0])
