"""The bending wavenumbers of one link at a frequency, and the regimes of its basis.

:func:`wavenumbers` evaluates the roots mu_+, mu_- of the bending characteristic equation
(the closed form is :func:`flexmodes.formulas.bending_wavenumbers`, shared with ``fem/``);
:func:`regime` says which of the three forms of the bounded bending basis
(:mod:`analytic.member.basis`) serves a frequency, and :func:`regime_breakpoints` where it
changes. TAU and Z2_HYBRID are the growth exponents at which it does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analytic.member.constants import Member
from flexmodes.formulas import bending_wavenumbers

#: Growth exponent above which the closed-form (decaying-exponential) bending basis is used.
#: e^-TAU = 0.05 keeps the two end-decaying exponentials well separated; below it the balanced
#: matrix exponential grows at most by about e^TAU = 20.
TAU = 3.0


#: Oscillation exponent z2 = sqrt(|mu_-|) L above which, when z1 <= TAU, the trigonometric pair
#: of mu_- is taken in closed form (hybrid regime) rather than through the matrix exponential,
#: whose accuracy degrades like eps * z2^2.
Z2_HYBRID = 6.0


@dataclass(frozen=True)
class Wavenumbers:
    """Roots mu = s^2 of the bending characteristic equation, for each frequency.

    Formulation: docs/FORMULATION.md (B.1).

    Attributes
    ----------
    mu_plus, mu_minus : ndarray, shape (m,)
        mu_+ (> 0 below the cut-off, < 0 above) and mu_- (< 0), 1/m^2.
    g_plus, g_minus : ndarray, shape (m,)
        mu_+ + q and mu_- + q with q = omega^2 rho / (k G), computed without cancellation
        (their product is -omega^2 rho S / (E I)); 1/m^2.
    """

    mu_plus: np.ndarray
    mu_minus: np.ndarray
    g_plus: np.ndarray
    g_minus: np.ndarray


def wavenumbers(mem: Member, omega: np.ndarray) -> Wavenumbers:
    """Bending wavenumbers of ``mem`` at circular frequencies ``omega`` (rad/s, shape (m,))."""
    w2 = np.asarray(omega, dtype=float) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        mu_p, mu_m, g_p, g_m = bending_wavenumbers(
            w2, mem.EI, mem.rhoS, mem.rhoI, mem.kGS, mem.timoshenko
        )
    return Wavenumbers(mu_plus=mu_p, mu_minus=mu_m, g_plus=g_p, g_minus=g_m)


def regime_breakpoints(mem: Member) -> np.ndarray:
    """Circular frequencies (rad/s, ascending) where the bending basis switches regime.

    Formulation: docs/FORMULATION.md (B.4).

    The omega > 0 where sqrt(|mu_+|) L = TAU or sqrt(|mu_-|) L = Z2_HYBRID and :func:`regime`
    changes value: one for Euler-Bernoulli; for Timoshenko up to five.
    """
    if not mem.timoshenko:
        return np.array([(TAU / mem.L) ** 2 * math.sqrt(mem.EI / mem.rhoS)])
    EI, rhoI, rhoS, kGS = mem.EI, mem.rhoI, mem.rhoS, mem.kGS
    a = EI * rhoS / (kGS * rhoI)  # E / (k G)
    A = rhoI * rhoS / kGS
    candidates = []
    # mu = +-m0 solves E I mu^2 + w rho I (1 + a) mu + w (w rho^2 I / kG - rho S) = 0, a
    # quadratic in w = omega^2; keep the roots where the root in question is mu_+ or mu_-
    for z in (TAU, Z2_HYBRID):
        m0 = (z / mem.L) ** 2
        for sign in (1.0, -1.0):
            roots = np.roots([A, sign * rhoI * (1.0 + a) * m0 - rhoS, EI * m0**2])
            candidates += [
                math.sqrt(w.real) for w in roots if abs(w.imag) <= 1e-12 * abs(w) and w.real > 0
            ]
    found = []
    for om in sorted(candidates):
        lo, hi = regime(mem, np.array([om * (1 - 1e-9), om * (1 + 1e-9)]))
        if lo != hi:
            found.append(om)
    return np.array(found)


def regime_of(mu_plus, mu_minus, length) -> np.ndarray:
    z1 = np.sqrt(np.abs(mu_plus)) * length
    z2 = np.sqrt(np.abs(mu_minus)) * length
    return np.where(z1 > TAU, 2, np.where(z2 > Z2_HYBRID, 1, 0))


def regime(mem: Member, omega: np.ndarray) -> np.ndarray:
    """Which bending basis is used at each frequency, shape (m,) of int.

    Formulation: docs/FORMULATION.md (B.4).

    0: balanced matrix exponential (low frequency: both growth and oscillation small);
    1: hybrid, entire rotation-normalised pair for mu_+ with the trigonometric pair for mu_-
    (near the Timoshenko cut-off, where mu_+ passes through 0 but mu_- is large);
    2: closed forms with end-decaying exponentials (z1 = sqrt(|mu_+|) L > TAU).
    """
    wn = wavenumbers(mem, np.asarray(omega, dtype=float))
    return regime_of(wn.mu_plus, wn.mu_minus, mem.L)
