"""The model summary of ``flexmodes check`` (flexmodes.summary), against closed forms."""

from __future__ import annotations

import math

import pytest

from flexmodes.model import Box, Circle, Custom, Joint, Link, Manipulator, Material, Rectangle, Tube
from flexmodes.summary import format_summary, section_text, summarise

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
#: The summary's numbers are the model's properties, a few flops each.
EXACT = 1e-14


def _arm(name: str = "arm") -> Manipulator:
    b, h, L = 0.02, 0.01, 1.0
    first = Link(length=L, material=STEEL, section=Rectangle(width=b, thickness=h), tip_mass=2.0)
    second = Link(length=0.5, material=STEEL, section=Circle(diameter=0.01), tip_inertia=1e-3)
    return Manipulator(
        name=name,
        links=(first, second),
        joints=(Joint(stiffness=0.0), Joint(angle_deg=30.0, stiffness=1e4)),
    )


def test_link_numbers_are_the_closed_forms() -> None:
    s = summarise(_arm()).links[0]
    b, h, L, nu = 0.02, 0.01, 1.0, 0.3
    A, I = b * h, b * h**3 / 12  # rectangle: A = b h, I = b h^3 / 12
    k = 10 * (1 + nu) / (12 + 11 * nu)  # Cowper (1966), solid rectangle
    G = 210e9 / (2 * (1 + nu))
    assert s.area == pytest.approx(A, rel=EXACT)
    assert s.second_moment == pytest.approx(I, rel=EXACT)
    assert s.EI == pytest.approx(210e9 * I, rel=EXACT)
    assert s.kGS == pytest.approx(k * G * A, rel=EXACT)
    assert s.mass == pytest.approx(7800 * A * L, rel=EXACT)
    assert s.slenderness == pytest.approx(L / h, rel=EXACT)
    # Timoshenko cut-off omega_c = sqrt(k G S / (rho I)), in Hz
    assert s.cutoff_hz == pytest.approx(
        math.sqrt(k * G * A / (7800 * I)) / (2 * math.pi), rel=EXACT
    )
    assert s.section == "rectangle 20 x 10 mm"


def test_joint_stiffness_against_the_links_it_joins() -> None:
    arm = _arm()
    shoulder, elbow = summarise(arm).joints
    assert shoulder.stiffness == 0.0 and shoulder.relative == ((1, 0.0),)
    ei_l = [link.EI / link.length for link in arm.links]
    assert [k for k, _ in elbow.relative] == [1, 2]
    assert [r for _, r in elbow.relative] == pytest.approx([1e4 / e for e in ei_l], rel=EXACT)
    rigid = summarise(arm.with_joint_stiffness(2, None)).joints[1]
    assert rigid.stiffness is None and rigid.relative == ()


def test_bodies_and_total_mass() -> None:
    arm = _arm()
    summary = summarise(arm)
    assert [b.link for b in summary.bodies] == [1, 2]
    assert summary.bodies[0].mass_ratio == pytest.approx(2.0 / arm.links[0].mass, rel=EXACT)
    links = sum(link.mass for link in arm.links)
    assert summary.total_mass == pytest.approx(links + 2.0, rel=EXACT)


def test_section_texts() -> None:
    assert section_text(Box(width=0.08, thickness=0.12, wall=0.005)) == "box 80 x 120 mm, wall 5 mm"
    assert section_text(Tube(diameter=0.03, wall=0.002)) == "tube 30 mm, wall 2 mm"
    assert section_text(Custom(area=1e-4, second_moment=1e-9)) == "custom"


def test_a_custom_section_without_shear_coefficient_has_no_shear_numbers() -> None:
    link = Link(length=1.0, material=STEEL, section=Custom(area=1e-4, second_moment=1e-9))
    s = summarise(Manipulator(name="c", links=(link,), joints=(Joint(),))).links[0]
    assert s.kGS is None and s.cutoff_hz is None


def test_the_text_has_every_table_and_escapes_the_name() -> None:
    text = format_summary(summarise(_arm("evil\x1b[2J\nforged line")))
    lines = text.splitlines()
    assert lines[0].startswith("evil\\x1b[2J\\nforged line: 2 links, total length 1.5 m")
    assert "\x1b" not in text
    header = next(line for line in lines if line.startswith("link "))
    for column in ("length (m)", "A (m^2)", "I (m^4)", "E I (N m^2)", "k G S (N)", "mass (kg)"):
        assert column in header
    assert "L/h" in header and "Timoshenko cut-off (Hz)" in header
    assert any(line.startswith("1      0            0 (pin)") for line in lines), text
    assert any(line.startswith("body on link") for line in lines)
