"""What a request to the exact solver may ask: its methods, its default and loosest
relative tolerance, and the checks of a request, shared by :func:`analytic.solve`, both\nmethods and
the estimates."""

from __future__ import annotations

import math

import numpy as np

from flexmodes.model import check_modes, check_theory

METHODS: tuple[str, ...] = ("dynamic-stiffness", "paper")


#: Default relative tolerance of the root refinement of both methods.
DEFAULT_RTOL = 1e-12


def check_request(theory: str, modes: int, method: str) -> None:
    """Refuse an unknown theory or method, or a mode count that is not an integer >= 1."""
    check_theory(theory)
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    check_modes(modes)


#: Loosest ``rtol`` accepted: the brackets must hold a single root well before that.
MAX_RTOL = 1e-2


def check_rtol(rtol: float) -> float:
    """Return ``rtol`` if it is a relative tolerance in (0, 1e-2], else raise ValueError."""
    if (
        isinstance(rtol, bool)
        or not isinstance(rtol, int | float)
        or not math.isfinite(rtol)
        or not 0.0 < rtol <= MAX_RTOL
    ):
        raise ValueError(f"rtol must be a number in (0, {MAX_RTOL:g}]; got {rtol!r}")
    return float(rtol)


def check_omega(omega) -> np.ndarray:
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if omega.ndim != 1 or np.any(~np.isfinite(omega)) or np.any(omega < 0):
        raise ValueError(f"omega must be finite circular frequencies >= 0 (rad/s); got {omega!r}")
    return omega
