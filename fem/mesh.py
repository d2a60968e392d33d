"""How fine a mesh must be, and how accurate a computed mode is: the elements' error law.

The error law. On a uniform link whose motion at circular frequency omega has the wavenumber
k (bending: kappa with kappa^4 = omega^2 rho S / (E I), or the larger Timoshenko root; axial:
omega / c), elements of length h put a relative error into the frequency of

    f_h / f - 1 = C (k h)^4 + O((k h)^6),   C = 1 / 1440,     docs/FORMULATION.md (E.8)

for the cubic Hermite beam and the quadratic bar alike (their eigenvalue error (k h)^4 / 720),
and at most that for the completed Timoshenko element (its constant falls from 1/1440 for
slender links to ~1/2000 at L/h = 2); tests/fem/test_error_law.py measures C for each element.
In a mode spread over several links, each link contributes in proportion to its share of the
mode's strain energy (the eigenvalue error is the energy of the interpolation error):

    e = C sum_i (k_i h_i)^4 U_i / U,

with U_i the strain energy of link i (bending and axial parts with their own k) and U the
mode's total, joint springs included (they carry no discretisation error). This is an
a-posteriori estimate (:func:`link_error_terms`): it takes the computed frequency and the
computed energy distribution, and costs one pass over the elements.

Missed modes. A mesh too coarse for a link pushes that link's modes far up, above higher
ones, so that the k-th computed mode is no longer an approximation of the k-th exact one
although its own error is small. No exact mode at or below omega is lost that way when every
link resolves omega, C (k_i h_i)^4 small for every i (:func:`resolution`, not weighted by
energy): that bound is therefore part of each mode's estimate.

The default mesh. Every link gets enough elements that C (k_i h_i)^4 <= target / MESH_MARGIN
at a frequency no lower than that of the highest requested mode: :func:`frequency_bound` gives
one from a count that cannot exceed the number of natural frequencies below it (the links
clamped at both ends, a constrained subsystem, have no more modes below omega than the arm:
Courant-Fischer; for each link at least floor(kappa L / pi) - 1 bending modes,
Wittrick-Williams' J_0 of a clamped-clamped beam, and floor(omega L / (pi c)) axial ones; the
Euler-Bernoulli kappa bounds the Timoshenko count from below too, its frequencies being lower
mode by mode).
"""

from __future__ import annotations

import math

import numpy as np

from flexmodes.formulas import largest_bending_wavenumber
from flexmodes.model import Link, Manipulator, check_theory

#: C of the error law, f_h / f - 1 = C (k h)^4 (see the module docstring).
ERROR_CONSTANT = 1.0 / 1440.0

#: The default mesh aims at this fraction of the requested accuracy, leaving room for the
#: O((k h)^6) terms and the energy shares the a-priori rule cannot know.
MESH_MARGIN = 4.0

#: Fewest elements a link gets on the default mesh (a link that only moves rigidly in the
#: requested modes still gets two).
MIN_ELEMENTS = 2


def wavenumbers(link: Link, omega: np.ndarray, theory: str) -> tuple[np.ndarray, np.ndarray]:
    """Bending and axial wavenumbers of ``link`` at circular frequencies ``omega``.

    Parameters
    ----------
    link : Link
    omega : array_like
        rad/s, any shape.
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}

    Returns
    -------
    bending, axial : ndarray, shape of ``omega``
        1/m. Bending: kappa = (omega^2 rho S / (E I))^(1/4), or for Timoshenko the larger
        root lambda_2 of docs/FORMULATION.md (F.6). Axial: omega / c (zero for the inextensible
        theory, whose links do not stretch).

    Notes
    -----
    docs/FORMULATION.md (F.9, F.10)
    """
    w2 = np.asarray(omega, float) ** 2
    tim = theory == "timoshenko"
    rho_i, kgs = (link.rhoI, link.kGS) if tim else (0.0, np.inf)
    bending = largest_bending_wavenumber(w2, link.EI, link.rhoS, rho_i, kgs, tim)
    axial = np.sqrt(w2) / link.material.wave_speed
    if theory == "inextensible":
        axial = np.zeros_like(axial)
    return bending, axial


def lower_count(manipulator: Manipulator, omega: float, theory: str) -> int:
    """A number of natural frequencies below ``omega`` (rad/s) the arm has at least.

    The sum over links of floor(kappa L / pi) - 1 (at least 0) bending modes of the link
    clamped at both ends (kappa the Euler-Bernoulli wavenumber) and, with axial dynamics,
    floor(omega L / (pi c)) axial ones (see the module docstring): the member counts J0 of
    docs/FORMULATION.md (W.2, W.3), less one for the Timoshenko bound.
    """
    count = 0
    for link in manipulator.links:
        kappa = (omega * omega * link.rhoS / link.EI) ** 0.25
        count += max(0, math.floor(kappa * link.length / math.pi) - 1)
        if theory != "inextensible":
            count += math.floor(omega * link.length / (math.pi * link.material.wave_speed))
    return count


def frequency_bound(manipulator: Manipulator, *, theory: str, modes: int) -> float:
    """A circular frequency (rad/s) at or above the ``modes``-th natural frequency.

    The lowest omega at which :func:`lower_count` reaches ``modes`` (rigid-body modes count
    as frequencies below every omega > 0), to 1 % (bisection in log omega).
    """
    check_theory(theory)
    # Start from the slowest link's first clamped-clamped scale and grow by decades.
    lo = min(
        (math.pi / link.length) ** 2 * math.sqrt(link.EI / link.rhoS) for link in manipulator.links
    )
    lo *= 1e-3
    hi = lo
    while lower_count(manipulator, hi, theory) < modes:
        lo, hi = hi, hi * 10.0
    while hi / lo > 1.01:
        mid = math.sqrt(lo * hi)
        if lower_count(manipulator, mid, theory) >= modes:
            hi = mid
        else:
            lo = mid
    return hi


def elements_for(link: Link, omega: float, theory: str, target: float) -> int:
    """Elements that keep C (k h)^4 <= ``target`` on ``link`` at ``omega`` (rad/s)."""
    bending, axial = wavenumbers(link, np.array(omega), theory)
    k = max(float(bending), float(axial))
    kh = (target / ERROR_CONSTANT) ** 0.25
    return max(MIN_ELEMENTS, math.ceil(k * link.length / kh))


def default_mesh(
    manipulator: Manipulator, *, theory: str, modes: int, rtol: float
) -> tuple[int, ...]:
    """Elements on each link for ``modes`` modes to ``rtol`` relative (see the module
    docstring): C (k_i h_i)^4 <= rtol / MESH_MARGIN at :func:`frequency_bound`.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> from fem.mesh import default_mesh
    >>> [default_mesh(arm, theory="euler-bernoulli", modes=m, rtol=1e-6) for m in (1, 20)]
    [(46,), (417,)]
    """
    omega = frequency_bound(manipulator, theory=theory, modes=modes)
    target = rtol / MESH_MARGIN
    return tuple(elements_for(link, omega, theory, target) for link in manipulator.links)


def resolution(
    manipulator: Manipulator, *, theory: str, elements: tuple[int, ...], omega: np.ndarray
) -> np.ndarray:
    """C (k_i h_i)^4 of each link at each frequency, k_i the larger of its bending and axial
    wavenumbers: the error law's bound for any mode at or below that frequency.

    Parameters
    ----------
    manipulator : Manipulator
    theory : str
    elements : tuple of int
        Elements on each link.
    omega : ndarray, shape (m,)
        Circular frequencies, rad/s.

    Returns
    -------
    ndarray, shape (n, m)
    """
    out = np.empty((manipulator.n_links, len(omega)))
    for i, (link, ne) in enumerate(zip(manipulator.links, elements, strict=True)):
        kb, ka = wavenumbers(link, omega, theory)
        out[i] = ERROR_CONSTANT * (np.maximum(kb, ka) * link.length / ne) ** 4
    return out


def link_error_terms(
    manipulator: Manipulator,
    *,
    theory: str,
    elements: tuple[int, ...],
    omega: np.ndarray,
    bending_energy: np.ndarray,
    axial_energy: np.ndarray,
) -> np.ndarray:
    """C (k h)^4 U_part / U of each link and mode: the terms of the error law,
    docs/FORMULATION.md (E.8).

    Parameters
    ----------
    manipulator : Manipulator
    theory : str
    elements : tuple of int
        Elements on each link.
    omega : ndarray, shape (m,)
        The modes' circular frequencies, rad/s.
    bending_energy, axial_energy : ndarray, shape (n, m)
        Each link's share of each mode's strain energy (bending with shear, and axial),
        fractions of the mode's total.

    Returns
    -------
    ndarray, shape (n, m)
        Relative frequency error contributed by each link to each mode.
    """
    out = np.empty_like(bending_energy)
    for i, (link, ne) in enumerate(zip(manipulator.links, elements, strict=True)):
        h = link.length / ne
        kb, ka = wavenumbers(link, omega, theory)
        bending, axial = (kb * h) ** 4 * bending_energy[i], (ka * h) ** 4 * axial_energy[i]
        out[i] = ERROR_CONSTANT * (bending + axial)
    return out
