"""Random manipulators for property-based tests (hypothesis strategies), shared by the
fuzz tests of every package.

The ranges are those the solvers promise to serve: 1-6 links, slenderness L/h 4..2000,
structural materials from polymers to steel (so E I differs between links by up to ~1e10),
bodies of 0..100 times a link's mass, shoulders clamped, pinned or on springs of
1e-2..1e12 N m/rad, elbows rigid, on springs or pinned, angles -180..180 degrees, every
theory, 1-60 modes. Tests import this module as ``arm_strategies`` (``tests/`` is on the
path: ``pythonpath`` in pyproject.toml).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from hypothesis import strategies as st

from flexmodes.model import THEORIES, Joint, Link, Manipulator, Material, Rectangle, Tube

#: (E Pa, rho kg/m^3, nu): steel, aluminium, titanium, CFRP (along the fibres), glass-filled
#: nylon, a soft polymer. Handbook values (e.g. Ashby, Materials Selection in Mechanical
#: Design, 4th ed., chart 4.3), rounded.
MATERIALS: tuple[tuple[float, float, float], ...] = (
    (210e9, 7800.0, 0.30),
    (70e9, 2700.0, 0.33),
    (110e9, 4430.0, 0.34),
    (150e9, 1600.0, 0.30),
    (8e9, 1400.0, 0.38),
    (3e8, 1100.0, 0.45),
)


@dataclass(frozen=True)
class Draw:
    """One drawn problem: an arm, a theory and how many modes to ask for."""

    arm: Manipulator
    theory: str
    modes: int


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(min_value=0.0, max_value=1.0).map(lambda u: lo * (hi / lo) ** u)


@st.composite
def links(draw: st.DrawFn, *, slenderness: tuple[float, float] = (4.0, 2000.0)) -> Link:
    """A link: length 0.1..3 m, L/h log-uniform in ``slenderness``, rectangle or tube,
    with a body of 0..100 link masses (0 one time in four)."""
    e, rho, nu = draw(st.sampled_from(MATERIALS))
    material = Material(youngs_modulus=e, density=rho, poisson_ratio=nu)
    length = draw(_log_uniform(0.1, 3.0))
    depth = length / draw(_log_uniform(*slenderness))
    if draw(st.booleans()):
        section = Rectangle(width=depth * draw(_log_uniform(0.5, 5.0)), thickness=depth)
    else:
        section = Tube(diameter=depth, wall=depth * draw(st.floats(0.03, 0.45)))
    link_mass = rho * section.area * length
    mass_ratio = draw(st.one_of(st.just(0.0), _log_uniform(1e-3, 100.0), _log_uniform(1e-3, 1.0)))
    tip_mass = mass_ratio * link_mass
    # a body of radius of gyration up to a fifth of the link's length
    tip_inertia = tip_mass * (length * draw(st.floats(0.0, 0.2))) ** 2
    return Link(
        length=length,
        material=material,
        section=section,
        tip_mass=tip_mass,
        tip_inertia=tip_inertia,
    )


def _stiffness(*, pins: bool) -> st.SearchStrategy[float | None]:
    choices = [st.none(), _log_uniform(1e-2, 1e12)]
    if pins:
        choices.append(st.just(0.0))
    return st.one_of(*choices)


@st.composite
def arms(
    draw: st.DrawFn,
    *,
    max_links: int = 6,
    slenderness: tuple[float, float] = (4.0, 2000.0),
    elbow_pins: bool = True,
) -> Manipulator:
    """A manipulator of 1..``max_links`` links in a random posture."""
    n = draw(st.integers(1, max_links))
    chain = tuple(draw(links(slenderness=slenderness)) for _ in range(n))
    angles = st.floats(-180.0, 180.0)
    shoulder = Joint(angle_deg=draw(angles), stiffness=draw(_stiffness(pins=True)))
    elbows = tuple(
        Joint(angle_deg=draw(angles), stiffness=draw(_stiffness(pins=elbow_pins)))
        for _ in range(n - 1)
    )
    return Manipulator(name="random arm", links=chain, joints=(shoulder, *elbows))


@st.composite
def problems(
    draw: st.DrawFn,
    *,
    theories: tuple[str, ...] = THEORIES,
    max_links: int = 6,
    max_modes: int = 60,
    elbow_pins: bool = True,
) -> Draw:
    """An arm, a theory of ``theories`` and a number of modes 1..``max_modes``."""
    arm = draw(arms(max_links=max_links, elbow_pins=elbow_pins))
    return Draw(
        arm=arm,
        theory=draw(st.sampled_from(theories)),
        modes=draw(st.integers(1, max_modes)),
    )


# --------------------------------------------------------------------------------------------
# Transformations whose effect on the natural frequencies is known exactly
# --------------------------------------------------------------------------------------------


def turned(arm: Manipulator, angle_deg: float) -> Manipulator:
    """The arm with its shoulder angle theta_1 set to ``angle_deg``: it turns the whole arm
    about O_1 (no gravity), so no frequency changes."""
    return replace(arm, joints=(replace(arm.joints[0], angle_deg=angle_deg), *arm.joints[1:]))


def mirrored(arm: Manipulator) -> Manipulator:
    """Every joint angle negated: the arm's mirror image in its base axis, with the same
    frequencies."""
    return replace(arm, joints=tuple(replace(j, angle_deg=-j.angle_deg) for j in arm.joints))


def similar(arm: Manipulator, s: float) -> Manipulator:
    """The geometrically similar arm: every length (links and sections) times ``s``, the
    materials kept, bodies' masses times s^3 and inertias times s^5, springs times s^3. Every
    natural frequency of every theory is the original's over ``s``.

    (E I ~ s^4, rho S ~ s^2 and L ~ s in E I V'''' = omega^2 rho S V give omega ~ 1 / s, as do
    the bar's c / L and the Timoshenko cut-off sqrt(k G S / (rho I)); the bodies and springs
    keep their ratios to the links' mass rho S L, rotary mass rho S L^3 and stiffness E I / L.)
    With s a power of two every scaled input is exact. Sections: rectangles and tubes (those
    :func:`links` draws)."""

    def section(sec):
        if isinstance(sec, Rectangle):
            return replace(sec, width=sec.width * s, thickness=sec.thickness * s)
        if isinstance(sec, Tube):
            return replace(sec, diameter=sec.diameter * s, wall=sec.wall * s)
        raise TypeError(f"similar: no scaling for a {type(sec).__name__} section")

    chain = tuple(
        replace(
            link,
            length=link.length * s,
            section=section(link.section),
            tip_mass=link.tip_mass * s**3,
            tip_inertia=link.tip_inertia * s**5,
        )
        for link in arm.links
    )
    joints = tuple(
        j if j.stiffness is None or j.stiffness == 0.0 else replace(j, stiffness=j.stiffness * s**3)
        for j in arm.joints
    )
    return replace(arm, links=chain, joints=joints)


def heavier(arm: Manipulator, k: int) -> Manipulator:
    """Link k's body made heavier: twice its mass and inertia plus 1 % of the link's mass
    (that at a fifth of the link's length): no frequency can rise (a larger mass matrix,
    Rayleigh's principle)."""
    link = arm.links[k]
    extra = 0.01 * link.mass
    body = replace(
        link,
        tip_mass=2.0 * link.tip_mass + extra,
        tip_inertia=2.0 * link.tip_inertia + extra * (0.2 * link.length) ** 2,
    )
    return replace(arm, links=(*arm.links[:k], body, *arm.links[k + 1 :]))


def stiffer(arm: Manipulator, k: int) -> Manipulator | None:
    """Joint k (0 the shoulder) made stiffer: a pin gets a spring of 1 N m/rad, a spring ten
    times its stiffness (a rigid joint beyond 1e11 N m/rad); no frequency can fall. None where
    the joint is rigid already."""
    joint = arm.joints[k]
    if joint.is_rigid:
        return None
    if joint.stiffness == 0.0:
        stiffness = 1.0
    elif joint.stiffness > 1e11:
        stiffness = None
    else:
        stiffness = 10.0 * joint.stiffness
    joints = (*arm.joints[:k], replace(joint, stiffness=stiffness), *arm.joints[k + 1 :])
    return replace(arm, joints=joints)


# --------------------------------------------------------------------------------------------
# A fixed long chain
# --------------------------------------------------------------------------------------------


def ten_link_chain(seed: int = 2024) -> Manipulator:
    """Ten aluminium links, slenderness 5 to 500 in a random order, random lengths (the two
    thickest doubled, so that their cut-offs fall within 200 modes), bodies and postures."""
    rng = np.random.default_rng(seed)
    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)
    slender = np.geomspace(5.0, 500.0, 10)
    rng.shuffle(slender)
    links = []
    for s in slender:
        length = float(rng.uniform(0.4, 1.0)) * (2.0 if s < 10 else 1.0)
        links.append(
            Link(
                length=length,
                material=alu,
                section=Rectangle(width=0.04, thickness=length / float(s)),
                tip_mass=float(rng.uniform(0.05, 1.0)),
                tip_inertia=float(rng.uniform(1e-5, 1e-3)),
            )
        )
    joints = [Joint()] + [Joint(angle_deg=float(rng.uniform(-150, 150))) for _ in range(9)]
    return Manipulator(name="ten-link chain", links=tuple(links), joints=tuple(joints))
