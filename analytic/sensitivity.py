"""Exact derivatives of the natural frequencies with respect to the case's parameters.

For a mass-normalised exact mode (phi^T M phi = 1, :mod:`analytic.modal`) the derivative of
its eigenvalue lambda = omega^2 follows from the stationarity of the Rayleigh quotient
(the dynamic stiffness is exact, so no discretisation enters):

- a joint stiffness k_j: d lambda / d k_j = dpsi_j^2, the squared relative rotation of the
  joint (the spring's energy form);
- a body mass M_i (at the end of link i): d lambda / d M_i = -lambda |u(O_{i+1})|^2;
- a body inertia J_i: d lambda / d J_i = -lambda Psi_i(L)^2;
- a joint angle theta_j (the distal chain turned about O_j): the angle enters only the
  translation compatibility u_j(0) = R(theta_j) u_{j-1}(L), whose Lagrange multiplier is the
  end force (-N_j(0), -T_j(0)) on link j; the envelope theorem then gives
  d lambda / d theta_j = 2 (T_j(0) U_j(0) - N_j(0) V_j(0)) (per radian), in the frame of
  link j: twice the moment about O_j of the force carried across the joint by its
  displacement. theta_1 changes nothing.

Then d omega / d p = (d lambda / d p) / (2 omega). A repeated frequency has no derivative
(its modes mix); a rigid-body mode (0 Hz) none that is finite: both are NaN.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from analytic.member.constants import PSI, N, T, U, V
from analytic.modal import joint_rotation, normalised_modes, rule_fields
from analytic.request import DEFAULT_RTOL
from flexmodes.blas import one_blas_thread
from flexmodes.model import Manipulator

#: The case-file keys whose frequency derivatives are exact here (0-based indices).
PARAMETER_KEYS = (
    "joints[J].stiffness",
    "joints[J].angle_deg",
    "links[I].tip_mass",
    "links[I].tip_inertia",
)
_KEY = re.compile(r"^(joints|links)\[(\d+)\]\.(stiffness|angle_deg|tip_mass|tip_inertia)$")


@dataclass(frozen=True)
class Parameter:
    """A parsed parameter key: ``kind`` in {stiffness, angle_deg, tip_mass, tip_inertia} and
    its 0-based ``index`` (a joint's or a link's)."""

    key: str
    kind: str
    index: int


def parse_key(key: str, manipulator: Manipulator) -> Parameter:
    """The :class:`Parameter` of ``key``; ValueError naming it if unknown or out of range."""
    m = _KEY.match(key.strip())
    ok = m is not None and (
        (m.group(1) == "joints" and m.group(3) in ("stiffness", "angle_deg"))
        or (m.group(1) == "links" and m.group(3) in ("tip_mass", "tip_inertia"))
    )
    if not ok:
        raise ValueError(f"{key}: not a parameter key; allowed: {', '.join(PARAMETER_KEYS)}")
    index = int(m.group(2))
    if index >= manipulator.n_links:
        raise ValueError(
            f"{key}: index {index} out of range; the case has {manipulator.n_links} "
            f"{m.group(1)} (0-based)"
        )
    return Parameter(key=key.strip(), kind=m.group(3), index=index)


@dataclass(frozen=True)
class Sensitivities:
    """d f_j / d p_k of the lowest natural frequencies.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (m,)
    keys : tuple of str
    derivatives : ndarray, shape (m, k)
        Hz per unit of each parameter (N m/rad, kg, kg m^2, degree); NaN for rigid-body and
        repeated modes.
    """

    frequencies_hz: np.ndarray
    keys: tuple[str, ...]
    derivatives: np.ndarray


def frequency_sensitivities(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    parameters,
    rtol: float = DEFAULT_RTOL,
) -> Sensitivities:
    """Exact derivatives of the ``modes`` lowest natural frequencies (see the module).

    Formulation: docs/FORMULATION.md (Q.7).

    Parameters
    ----------
    manipulator : Manipulator
    theory : str
    modes : int
    parameters : sequence of str
        Case-file keys (:data:`PARAMETER_KEYS`, 0-based), e.g. ``joints[1].stiffness``.

    Raises
    ------
    ValueError
        For an unknown key, or the stiffness of a rigid joint (it has none to vary).

    Examples
    --------
    The derivative of each frequency with respect to the payload of a strip, against a
    central difference of the exact solver:

    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> strip = Rectangle(width=0.02, thickness=0.01)
    >>> def arm(mass):
    ...     link = Link(length=1.0, material=steel, section=strip, tip_mass=mass)
    ...     return Manipulator(name="strip", links=(link,), joints=(Joint(),))
    >>> import analytic
    >>> from analytic.sensitivity import frequency_sensitivities
    >>> s = frequency_sensitivities(arm(0.5), modes=2, parameters=["links[0].tip_mass"])
    >>> s.keys, s.derivatives.shape  # Hz per kg, (modes, parameters)
    (('links[0].tip_mass',), (2, 1))
    >>> h = 1e-4
    >>> fd = (analytic.solve(arm(0.5 + h), modes=2).frequencies_hz
    ...       - analytic.solve(arm(0.5 - h), modes=2).frequencies_hz) / (2 * h)
    >>> bool(abs(s.derivatives[:, 0] - fd).max() < 1e-6 * abs(fd).max())
    True
    """
    params = [parse_key(k, manipulator) for k in parameters]
    for p in params:
        if p.kind == "stiffness" and manipulator.joints[p.index].is_rigid:
            raise ValueError(
                f"{p.key}: the joint is rigid; only an elastic joint's stiffness varies"
            )
    nm = normalised_modes(manipulator, theory=theory, modes=modes, rtol=rtol)
    with one_blas_thread():
        _, _, _, start, end = rule_fields(manipulator, nm)
    lam = nm.omega**2
    rot = joint_rotation(manipulator, start, end)
    out = np.zeros((lam.size, len(params)))
    for k, p in enumerate(params):
        i = p.index
        if p.kind == "stiffness":
            d = rot[:, i] ** 2
        elif p.kind == "tip_mass":
            d = -lam * (end[:, i, U] ** 2 + end[:, i, V] ** 2)
        elif p.kind == "tip_inertia":
            d = -lam * end[:, i, PSI] ** 2
        else:  # angle_deg: per degree
            s = start[:, i]
            d = 2.0 * (s[:, T] * s[:, U] - s[:, N] * s[:, V]) * (math.pi / 180.0)
            if i == 0:
                d = np.zeros_like(lam)
        out[:, k] = d
    with np.errstate(divide="ignore", invalid="ignore"):
        df = out / (4.0 * math.pi * nm.omega[:, None])
    mult = np.asarray(nm.details.get("multiplicity", np.ones(lam.size)))
    df[(nm.omega == 0.0) | (mult > 1)] = np.nan
    return Sensitivities(
        frequencies_hz=nm.omega / (2.0 * math.pi),
        keys=tuple(p.key for p in params),
        derivatives=df,
    )
