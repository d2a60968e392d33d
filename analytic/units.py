"""Units of the exact solve: the manipulator in its own scales, and inputs double precision
cannot carry.

Both exact methods work in SI numbers, and their intermediate quantities (L^4, omega^2 rho S
L^4 / E I, the pencil of the estimates, ...) overflow or underflow long before the inputs do: a
Young's modulus of 1e300 Pa or a link 1e12 m long ended in numpy errors and RuntimeWarnings.
Natural frequencies scale exactly with the units, so the solve runs on the same arm expressed
in units of its own length, mass and time (:func:`scaled`), each a power of two (so that the
scaled inputs are the SI ones with their exponents shifted, exactly), and the frequencies come
back divided by the time unit. What is left out of range after that (a single link 1e300 times
stiffer than the others, a quantity below the smallest normal double) is refused with the
reason (:class:`flexmodes.errors.SolverError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmodes.errors import SolverError
from flexmodes.model import Custom, Joint, Link, Manipulator, Material

#: After scaling, every link's length, stiffnesses (E I, E S, k G S) and mass per length
#: lie within this factor of 1, the bodies below it (a joint spring above it is a rigid
#: joint, to 1 / RANGE of the links' own stiffness, exactly so in double precision): the
#: solvers form products of up to about eight such quantities (omega^2 rho S L^4 / E I at
#: thousands of modes, the pencils of the estimates), which stay finite below 1e300.
RANGE = 1e30

#: Smallest positive input quantity kept: the smallest normal double (a subnormal one has
#: lost precision already).
TINY = np.finfo(float).tiny


@dataclass(frozen=True)
class Scaled:
    """A manipulator in units of its own scales.

    Attributes
    ----------
    manipulator : Manipulator
        The same arm in those units (sections as :class:`flexmodes.model.Custom` with the
        area, second moment, depth and shear coefficient of the original).
    length, mass, time : float
        The units, m, kg, s (powers of two): lengths are divided by ``length``, masses by
        ``mass``, circular frequencies multiplied by ``time``; the conversions themselves
        shift exponents (``math.ldexp``), so a unit beyond double range (inf or 0 here) does
        not matter to them.
    """

    manipulator: Manipulator
    length: float
    mass: float
    time: float
    time_exponent: int

    def frequency(self, omega):
        """Circular frequencies of the scaled arm in rad/s: over the time unit, exactly."""
        return np.ldexp(np.asarray(omega, dtype=float), -self.time_exponent)


def _quantity(owner: str, name: str, value: float, *, zero: bool = False) -> float:
    """``value`` if it is a usable positive double (or 0 where allowed), else SolverError."""
    v = float(value)
    if (zero and v == 0.0) or (math.isfinite(v) and v >= TINY):
        return v
    what = "not finite" if not math.isfinite(v) else f"{v:.3g}, below {TINY:.3g}"
    raise SolverError(
        "analytic",
        f"{owner}: {name} is {what}: the model's scales exceed what double precision carries",
    )


def _shifted(value: float, exponent: int) -> float:
    """value * 2 ** exponent, exactly (inf or 0 beyond double range)."""
    try:
        return math.ldexp(value, exponent)
    except OverflowError:
        return math.copysign(math.inf, value)


def _power_of_two(exponent: int) -> float:
    """2 ** exponent (inf or 0 beyond double range)."""
    try:
        return math.ldexp(1.0, exponent)
    except OverflowError:
        return math.inf


def scaled(manipulator: Manipulator, theory: str) -> Scaled:
    """``manipulator`` in units of its own scales (see the module docstring).

    The length unit is the geometric mean of the link lengths, the mass unit that of the
    links' masses, the time unit that of the links' 1 / omega_ref = L^2 sqrt(rho S / (E I)),
    each rounded to a power of two; computed from logarithms, so that no product of inputs
    overflows on the way.

    Raises
    ------
    flexmodes.errors.SolverError
        When a derived input (E I, rho S, ...) is not a finite normal double, or a scaled
        quantity lies outside RANGE (a link whose stiffness or mass differs from the others'
        by more than that), naming the link or joint and the quantity.
    """
    timoshenko = theory == "timoshenko"
    links = manipulator.links
    logs_l, logs_m, logs_t = [], [], []
    for i, link in enumerate(links):
        owner = f"link {i + 1}"
        try:
            # (the section's area and second moment are computed in Python floats, whose
            # powers raise on overflow)
            derived = (link.length, link.EI, link.rhoS, link.ES, link.mass, link.section.depth)
        except OverflowError:
            raise SolverError(
                "analytic",
                f"{owner}: its section's area or second moment overflows double precision",
            ) from None
        length = _quantity(owner, "length", derived[0])
        ei = _quantity(owner, "bending stiffness E I", derived[1])
        rhos = _quantity(owner, "mass per length rho S", derived[2])
        _quantity(owner, "axial stiffness E S", derived[3])
        mass = _quantity(owner, "mass rho S L", derived[4])
        _quantity(owner, "section depth", derived[5])
        logs_l.append(math.log2(length))
        logs_m.append(math.log2(mass))
        logs_t.append(2.0 * math.log2(length) + 0.5 * (math.log2(rhos) - math.log2(ei)))
    # the units as exponents of two (their products could overflow where the quantities do
    # not): a value in SI over 2^e is ldexp(value, -e), exact
    el, em, et = (round(float(np.mean(x))) for x in (logs_l, logs_m, logs_t))
    if abs(et) > 1000:
        raise SolverError(
            "analytic",
            f"the arm's natural frequencies are of order 1e{-et * math.log10(2.0):.0f} rad/s, "
            "beyond double precision",
        )

    def unit(length: int, mass: int, time: int):
        e = length * el + mass * em + time * et
        return lambda value: _shifted(float(value), -e)

    per_length = unit(1, 0, 0)
    per_area, per_second_moment = unit(2, 0, 0), unit(4, 0, 0)
    per_mass = unit(0, 1, 0)
    per_stress = unit(-1, 1, -2)  # Pa = kg / (m s^2)
    per_density = unit(-3, 1, 0)
    per_spring = unit(2, 1, -2)  # N m / rad = kg m^2 / s^2
    per_inertia = unit(2, 1, 0)
    out_links = []
    for i, link in enumerate(links):
        owner = f"link {i + 1}"
        mat = link.material
        # each factor shifted in exponent only (the units are powers of two); the ranges are
        # checked on what the equations hold, the products
        material = Material(
            youngs_modulus=_quantity(owner, "Young's modulus", per_stress(mat.youngs_modulus)),
            density=_quantity(owner, "density", per_density(mat.density)),
            shear_modulus=_quantity(owner, "shear modulus", per_stress(mat.G)),
        )
        section = Custom(
            area=_quantity(owner, "area", per_area(link.area)),
            second_moment=_quantity(owner, "second moment", per_second_moment(link.second_moment)),
            shear_coefficient=link.k if link.has_shear_coefficient else None,
            depth_hint=_quantity(owner, "depth", per_length(link.section.depth)),
        )
        scaled_link = Link(
            length=_in_range(owner, "length", per_length(link.length)),
            material=material,
            section=section,
            tip_mass=_in_range(owner, "tip mass", per_mass(link.tip_mass), zero=True),
            tip_inertia=_in_range(owner, "tip inertia", per_inertia(link.tip_inertia), zero=True),
        )
        for name, value in (
            ("bending stiffness E I", scaled_link.EI),
            ("axial stiffness E S", scaled_link.ES),
            ("mass per length rho S", scaled_link.rhoS),
            ("rotary inertia rho I", scaled_link.rhoI),
        ) + ((("shear stiffness k G S", scaled_link.kGS),) if timoshenko else ()):
            _in_range(owner, name, value)
        out_links.append(scaled_link)
    joints = []
    for joint in manipulator.joints:
        k = joint.stiffness
        if k is not None and k != 0.0:
            k = per_spring(k)
            if not math.isfinite(k) or k > RANGE:
                # rigid to within 1 / RANGE of the links' own stiffness: exactly so in double
                # precision
                k = None
        joints.append(Joint(angle_deg=joint.angle_deg, stiffness=k))
    arm = Manipulator(
        name=manipulator.name,
        links=tuple(out_links),
        joints=tuple(joints),
        description=manipulator.description,
    )
    return Scaled(
        manipulator=arm,
        length=_power_of_two(el),
        mass=_power_of_two(em),
        time=_power_of_two(et),
        time_exponent=et,
    )


def _in_range(owner: str, name: str, value: float, *, zero: bool = False) -> float:
    """``value`` (scaled) if within RANGE of 1, else SolverError. With ``zero`` (a body's
    mass or inertia: an additive term, harmless however small) any value from 0 to RANGE."""
    v = float(value)
    if zero and 0.0 <= v <= RANGE:
        return v
    if math.isfinite(v) and 1.0 / RANGE <= v <= RANGE:
        return v
    raise SolverError(
        "analytic",
        f"{owner}: its {name} is {v:.3g} times the arm's own scale, outside [{1 / RANGE:g}, "
        f"{RANGE:g}]: the model's scales span more than the exact methods carry in double "
        "precision",
    )


__all__ = ["RANGE", "Scaled", "scaled"]
