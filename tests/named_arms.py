"""Named hard arms: the ones the bug reports describe, built from their descriptions.

Every builder returns a :class:`~flexmodes.model.Manipulator`; the parameters not given in a
report (sections, the stiff arm's density) are chosen here and stated in each docstring. Tests
import this module as ``named_arms`` (``tests/`` is on the path).
"""

from __future__ import annotations

from flexmodes.model import Joint, Link, Manipulator, Material, Rectangle, Tube

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
ALUMINIUM = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)

#: The stiff arms are "massless": this fraction of steel's density (their mass is then ~1e-5
#: of the bodies they carry).
LIGHT = 1e-6


def _stiff(ratio: float) -> Material:
    """Steel's E times ``ratio`` (the E I ratio on an equal section), nearly massless."""
    return Material(youngs_modulus=210e9 * ratio, density=7800.0 * LIGHT, poisson_ratio=0.3)


def eccentric_mass(ratio: float = 1e8) -> Manipulator:
    """A tube cantilever carrying a 1000 kg mass 1 m off its axis, the mass reached by a stiff
    massless arm at 90 degrees (E I ratio ``ratio``).

    The tube: steel, 2 m, 100 mm outer diameter, 5 mm wall; the arm: the same section, 1 m.
    """
    tube = Tube(diameter=0.1, wall=0.005)
    return Manipulator(
        name=f"eccentric mass, E I ratio {ratio:g}",
        links=(
            Link(length=2.0, material=STEEL, section=tube),
            Link(length=1.0, material=_stiff(ratio), section=tube, tip_mass=1000.0),
        ),
        joints=(Joint(), Joint(angle_deg=90.0)),
    )


def steel_strip(ratio: float = 1e8) -> Manipulator:
    """A 2 m steel strip carrying a 200 kg body on a stiff, light 0.5 m arm at 90 degrees.

    The strip: 50 mm x 5 mm; the arm: the same section, E I ratio ``ratio``; the body a point
    mass.
    """
    strip = Rectangle(width=0.05, thickness=0.005)
    return Manipulator(
        name=f"steel strip, E I ratio {ratio:g}",
        links=(
            Link(length=2.0, material=STEEL, section=strip),
            Link(length=0.5, material=_stiff(ratio), section=strip, tip_mass=200.0),
        ),
        joints=(Joint(), Joint(angle_deg=90.0)),
    )


def thin_links_thick_link() -> Manipulator:
    """Two thin aluminium links (L/h ~ 500) carrying a thick one (L/h = 5.7, E I 1e6 times
    theirs), on a shoulder spring: found in 4 of 300 random arms."""

    def link(length: float, h: float, m: float = 0.0, j: float = 0.0) -> Link:
        sec = Rectangle(width=0.03, thickness=h)
        return Link(length=length, material=ALUMINIUM, section=sec, tip_mass=m, tip_inertia=j)

    return Manipulator(
        name="thin links, thick link",
        links=(
            link(1.02455, 0.00154),
            link(0.73399, 0.0015655),
            link(0.83055, 0.146695, 1.839, 8.856e-3),
        ),
        joints=(
            Joint(stiffness=5.2344e4),
            Joint(angle_deg=96.666),
            Joint(angle_deg=119.259),
        ),
    )


def three_thin_thick() -> Manipulator:
    """Three thin links carrying a thick one: thicknesses 1 mm, 1 mm, 100 mm (steel strips
    20 mm wide, 1 m, 0.8 m and 0.6 m long, elbows at 30, -45 degrees)."""

    def link(length: float, h: float) -> Link:
        return Link(length=length, material=STEEL, section=Rectangle(width=0.02, thickness=h))

    return Manipulator(
        name="three thin-thick",
        links=(link(1.0, 0.001), link(0.8, 0.001), link(0.6, 0.1)),
        joints=(Joint(), Joint(angle_deg=30.0), Joint(angle_deg=-45.0)),
    )


def short_link(length: float = 1e-3) -> Manipulator:
    """A chain of ordinary links with one very short one in the middle: steel, 20 x 10 mm,
    links of 0.8 m, ``length`` and 0.6 m, elbows at 40 and -60 degrees, a 1 kg body at the
    tip."""
    sec = Rectangle(width=0.02, thickness=0.01)
    return Manipulator(
        name=f"short link of {length:g} m",
        links=(
            Link(length=0.8, material=STEEL, section=sec, tip_mass=0.5, tip_inertia=1e-4),
            Link(length=length, material=STEEL, section=sec),
            Link(length=0.6, material=STEEL, section=sec, tip_mass=1.0, tip_inertia=1e-3),
        ),
        joints=(Joint(), Joint(angle_deg=40.0), Joint(angle_deg=-60.0)),
    )
