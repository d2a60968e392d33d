"""Strain energies of one link's fields, and the Gauss-Legendre rule that integrates them.

:func:`gauss_rule` places 16 points on every segment of at most half a wavelength of the
fastest field (to machine precision for products of the fields); :func:`strain_energies`
splits a mode's strain energy into its axial and bending parts.
"""

from __future__ import annotations

import math

import numpy as np

from analytic.member.basis import member_states
from analytic.member.constants import M, Member, N, T
from analytic.member.wavenumbers import wavenumbers

#: The Gauss-Legendre rule of every energy integral: 16 points a segment of at most half a
#: wavelength integrate the products of the fields to machine precision.
GAUSS_POINTS = 16
GAUSS_NODES, GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(GAUSS_POINTS)


def gauss_rule(mem: Member, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre points (m) and weights on [0, L] that integrate products of the
    fields of ``mem`` at ``omega`` to machine precision: 16 points on every segment of at most
    half a wavelength of the fastest field (a degree-31 rule on half a period).

    Returns
    -------
    x, w : ndarray, shape (p,)
    """
    wn = wavenumbers(mem, np.array([float(omega)]))
    k_max = max(
        math.sqrt(abs(float(wn.mu_minus[0]))),
        0.0 if mem.axially_rigid else float(omega) / mem.wave_speed,
    )
    segments = max(1, math.ceil(k_max * mem.L / math.pi))
    h = mem.L / segments
    left = h * np.arange(segments)
    x = (left[:, None] + 0.5 * h * (GAUSS_NODES[None, :] + 1.0)).ravel()
    w = np.tile(0.5 * h * GAUSS_WEIGHTS, segments)
    return x, w


def strain_energies(mem: Member, omega: float, coefficients: np.ndarray) -> tuple[float, float]:
    """Axial and flexural (bending + shear) strain energy of one member's field.

    Formulation: docs/FORMULATION.md (S.1).

    Parameters
    ----------
    mem : Member
    omega : float
        Circular frequency, rad/s.
    coefficients : ndarray, shape (6,)
        Coefficients of the basis of :func:`member_states` at ``omega``.

    Returns
    -------
    axial, flexural : float
        Strain energies, J (per unit amplitude of the coefficients). The axial energy of an
        inextensible member is 0.
    """
    x, w = gauss_rule(mem, omega)
    states = member_states(mem, None, np.array([omega]), x)[0] @ coefficients
    if mem.axially_rigid:
        axial = 0.0
    else:
        axial = 0.5 * float(np.sum(w * states[:, N] ** 2) / mem.ES)
    flex = 0.5 * float(np.sum(w * states[:, M] ** 2) / mem.EI)
    if mem.timoshenko:
        flex += 0.5 * float(np.sum(w * states[:, T] ** 2) / mem.kGS)
    return axial, flex
