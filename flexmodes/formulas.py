"""Closed forms that more than one solver package needs, kept once in the core.

``analytic/`` and ``fem/`` never import each other; a formula both use lives here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["WavenumberSquares", "bending_wavenumbers", "largest_bending_wavenumber"]


class WavenumberSquares(NamedTuple):
    """The roots mu = s^2 of the bending characteristic equation and their shifts, 1/m^2.

    ``mu_plus`` (> 0 below the Timoshenko cut-off, < 0 above) and ``mu_minus`` (< 0);
    ``g_plus``, ``g_minus`` = mu_+ + q, mu_- + q with q = omega^2 rho / (k G), computed without
    cancellation (their product is -omega^2 rho S / (E I)). Arrays of the broadcast shape of
    the arguments of :func:`bending_wavenumbers`.
    """

    mu_plus: np.ndarray
    mu_minus: np.ndarray
    g_plus: np.ndarray
    g_minus: np.ndarray


def _minus_root_numerator(w2, EI, rhoS, rhoI, kGS):
    """b + sqrt(disc) = -2 E I mu_- of the Timoshenko quadratic (:func:`bending_wavenumbers`)."""
    a = EI * rhoS / (kGS * rhoI)  # E / (k G)
    b = w2 * rhoI * (1.0 + a)
    disc = np.sqrt((w2 * rhoI * (1.0 - a)) ** 2 + 4.0 * w2 * rhoS * EI)
    return b + disc


def largest_bending_wavenumber(w2, EI, rhoS, rhoI, kGS, timoshenko: bool) -> np.ndarray:
    """sqrt(-mu_-), the wavenumber of the oscillating bending pair: the largest of the motion
    at omega (``w2`` = omega^2; the other arguments as in :func:`bending_wavenumbers`), 1/m.

    Euler-Bernoulli: (omega^2 rho S / (E I))^(1/4). Only mu_- is formed, so that a frequency
    far above any mode (a mesh or budget estimate) raises no overflow in the other roots.

    Examples
    --------
    >>> float(largest_bending_wavenumber(16.0, 1.0, 1.0, 0.0, float("inf"), timoshenko=False))
    2.0
    """
    if not timoshenko:
        return (w2 * rhoS / EI) ** 0.25
    return np.sqrt(_minus_root_numerator(w2, EI, rhoS, rhoI, kGS) / (2.0 * EI))


def bending_wavenumbers(w2, EI, rhoS, rhoI, kGS, timoshenko: bool) -> WavenumberSquares:
    """The Timoshenko (or Euler-Bernoulli) bending wavenumbers, squared.

    Formulation: docs/FORMULATION.md (F.5, F.6, F.10, B.1).

    For harmonic motion at omega (``w2`` = omega^2, rad^2/s^2) of a uniform beam of bending
    stiffness ``EI`` (N m^2), mass ``rhoS`` (kg/m), rotary inertia ``rhoI`` (kg m) and shear
    stiffness ``kGS`` (N), the deflection goes like e^{s x} with mu = s^2 a root of
    E I mu^2 + omega^2 rho I (1 + a) mu + omega^2 (omega^2 rho^2 I / (k G) - rho S) = 0,
    a = E I rho S / (k G S rho I) (``docs/FORMULATION.md``); for Euler-Bernoulli
    (``timoshenko`` False) mu = +-sqrt(omega^2 rho S / (E I)). The largest wavenumber of the
    motion is sqrt(-mu_-). Arguments broadcast (complex moduli, a loss factor, pass through).

    Returns
    -------
    WavenumberSquares

    Examples
    --------
    >>> import math
    >>> mu = bending_wavenumbers(4.0, 1.0, 1.0, 0.0, math.inf, timoshenko=False)
    >>> float(mu.mu_plus), float(mu.mu_minus)
    (2.0, -2.0)
    """
    if not timoshenko:
        a2 = np.sqrt(w2 * rhoS / EI)
        return WavenumberSquares(a2, -a2, a2, -a2)
    bd = _minus_root_numerator(w2, EI, rhoS, rhoI, kGS)
    mu_minus = -bd / (2.0 * EI)
    # c / EI with c = omega^2 rho S (omega^2 / omega_c^2 - 1), factored to keep its sign exact
    w_over = np.sqrt(w2 * rhoI / kGS)
    c = w2 * rhoS * (w_over - 1.0) * (w_over + 1.0)
    pos = np.real(bd) > 0  # real part: complex moduli (a loss factor) pass through
    mu_plus = np.where(pos, -2.0 * c / np.where(pos, bd, 1.0), 0.0)
    q = w2 * rhoS / kGS
    g_plus = mu_plus + q
    g_minus = mu_minus + q
    prod = -w2 * rhoS / EI
    # recompute the factor that suffered more cancellation from the exact product
    tiny = np.finfo(float).tiny
    canc_plus = (np.abs(mu_plus) + q) / np.maximum(np.abs(g_plus), tiny)
    canc_minus = (np.abs(mu_minus) + q) / np.maximum(np.abs(g_minus), tiny)
    use_minus = (canc_plus > canc_minus) & (g_minus != 0)
    use_plus = (canc_plus <= canc_minus) & (g_plus != 0)
    g_plus2 = np.where(use_minus, prod / np.where(use_minus, g_minus, 1.0), g_plus)
    g_minus2 = np.where(use_plus, prod / np.where(use_plus, g_plus, 1.0), g_minus)
    return WavenumberSquares(mu_plus, mu_minus, g_plus2, g_minus2)
