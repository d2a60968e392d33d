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

from dataclasses import dataclass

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
