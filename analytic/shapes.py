"""From exact member coefficients to mode shapes at the common stations and energy shares.

Both exact methods describe a mode by its circular frequency and the six basis coefficients of
every link (:func:`analytic.member.basis.member_states`); everything a :class:`ModalResult` needs
follows from those here, the same way for both methods.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analytic.member.basis import basis_states
from analytic.member.constants import PSI, M, N, T, U, V, member_table
from analytic.member.energies import GAUSS_NODES, GAUSS_POINTS, GAUSS_WEIGHTS
from flexmodes.formulas import bending_wavenumbers
from flexmodes.model import Manipulator, stations


def wavenumbers_of(table, omega: float) -> np.ndarray:
    """The fastest wavenumber of each member at ``omega``: bending sqrt(|mu_-|) and, unless
    inextensible, axial omega / c, 1/m, shape (n,)."""
    w2 = np.full(table.n, float(omega) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu_minus = bending_wavenumbers(
            w2, table.EI, table.rhoS, table.rhoI, table.kGS, table.timoshenko
        )[1]
    k = np.sqrt(np.abs(mu_minus))
    if not table.axially_rigid:
        k = np.maximum(k, float(omega) / table.wave_speed)
    return k


@dataclass(frozen=True)
class ExactModes:
    """What an exact method hands back.

    Attributes
    ----------
    omega : ndarray, shape (m,)
        Circular natural frequencies, rad/s, ascending (0.0 for rigid-body modes).
    coefficients : ndarray, shape (m, n, 6)
        Basis coefficients of each link in each mode (the basis of
        :func:`analytic.member.basis.member_states` at that frequency).
    details : dict
        Method-specific, JSON-able metadata (residuals, multiplicities, counts, ...).
    """

    omega: np.ndarray
    coefficients: np.ndarray
    details: dict[str, Any] = field(default_factory=dict)


#: The basis states of at most about this many bytes are formed at once: modes are sampled
#: and integrated in chunks, so that memory stays linear in the number of modes (one
#: quadrature rule for all modes would need as many points as the fastest mode, for every
#: mode: memory growing with the square of the mode count).
CHUNK_BYTES = 64 * 2**20

#: Bytes of the basis-state kernel per (mode, member, abscissa): the six states of six basis
#: functions and the bending work arrays (analytic.member.basis.basis_states), a few copies.
STATE_BYTES = 1024


def memory_bytes(n: int, modes: int) -> int:
    """Estimated peak bytes of the shapes and energy shares of ``modes`` modes of an n-link
    arm: a chunk of basis states (CHUNK_BYTES) and the sampled shapes (STATIONS_PER_LINK per
    link, local and global, a few copies: about 3 kB a link and mode)."""
    return int(CHUNK_BYTES + 3072 * n * modes)


def _fit(count: int, per_mode: int) -> int:
    """How many of ``count`` modes of ``per_mode`` bytes each fit in CHUNK_BYTES (>= 1)."""
    return min(count, max(1, int(CHUNK_BYTES // max(per_mode, 1))))


def _chunks(count: int, per_mode: int) -> list[slice]:
    """Slices of ``count`` modes, each holding at most CHUNK_BYTES of ``per_mode`` bytes."""
    step = _fit(count, per_mode)
    return [slice(a, min(a + step, count)) for a in range(0, count, step)]


def sample_modes(
    manipulator: Manipulator, theory: str, modes: ExactModes
) -> tuple[np.ndarray, np.ndarray]:
    """Local axial and transverse displacement of every mode at the common stations.

    Returns
    -------
    u_local, v_local : ndarray, shape (m, n, STATIONS_PER_LINK)
    """
    st = stations(manipulator)
    table = member_table(manipulator.links, theory)
    m, n, p = modes.omega.size, table.n, st.x.shape[1]
    out = np.zeros((m, n, p, 2))
    for part in _chunks(m, n * p * STATE_BYTES):
        states = basis_states(table, modes.omega[part], st.x).states[..., [U, V], :]
        out[part] = np.einsum("mnpsb,mnb->mnps", states, modes.coefficients[part])
    return out[..., 0], out[..., 1]


def link_rule(table, omega_max: float) -> tuple[np.ndarray, np.ndarray]:
    """One composite Gauss-Legendre rule per link that integrates products of the fields of
    every mode up to ``omega_max`` (rad/s) to machine precision: 16 points on every segment of
    at most half a wavelength of the fastest field (as :func:`analytic.member.energies.gauss_rule`),
    the same number of segments on every link.

    Returns
    -------
    x, w : ndarray, shape (n, q)
        Abscissae (m) and weights (m) on each link.
    """
    wn = wavenumbers_of(table, omega_max)
    segments = max(1, int(np.ceil(np.max(wn * table.L) / np.pi)))
    h = table.L / segments
    left = h[:, None] * np.arange(segments)[None, :]
    x = (left[:, :, None] + 0.5 * h[:, None, None] * (GAUSS_NODES + 1.0)).reshape(table.n, -1)
    w = (0.5 * h[:, None, None] * np.broadcast_to(GAUSS_WEIGHTS, (segments, GAUSS_POINTS))).reshape(
        table.n, -1
    )
    return x, w


def axial_energy_fraction(manipulator: Manipulator, theory: str, modes: ExactModes) -> np.ndarray:
    """Share of each mode's strain energy stored in axial strain, shape (m,).

    Formulation: docs/FORMULATION.md (S.1, S.2).

    The denominator holds the links' axial, bending and shear energy and the joint springs'
    energy k_T (Psi_after - Psi_before)^2 / 2. NaN for a rigid-body (0 Hz) mode.
    """
    omega = modes.omega
    table = member_table(manipulator.links, theory)
    share = np.full(omega.size, np.nan)
    start = 0
    while start < omega.size:
        # a chunk of modes shares one composite Gauss rule, fine enough for its fastest mode
        # (modes ascend) and for every link; as many modes as fit in CHUNK_BYTES at it
        per = table.n * STATE_BYTES
        step = _fit(omega.size - start, per * _rule_points(table, float(omega[start])))
        step = _fit(step, per * _rule_points(table, float(omega[start + step - 1])))
        stop = start + step
        part = slice(start, stop)
        sub = ExactModes(omega=omega[part], coefficients=modes.coefficients[part])
        share[part] = _axial_share(manipulator, table, sub)
        start = stop
    return share


def _rule_points(table, omega: float) -> int:
    """Points per link of the Gauss rule of :func:`_axial_share` at ``omega`` (those of
    :func:`link_rule` and the two ends)."""
    return link_rule(table, omega)[0].shape[1] + 2


def _axial_share(manipulator: Manipulator, table, modes: ExactModes) -> np.ndarray:
    omega = modes.omega
    # one composite Gauss rule per link, fine enough for the fastest of these modes and for
    # every link (link_rule)
    x, w = link_rule(table, float(omega.max(initial=0.0)))
    ends = np.stack([np.zeros(table.n), table.L], axis=1)
    states = basis_states(table, omega, np.concatenate([x, ends], axis=1)).states
    fields = np.einsum("mnpsb,mnb->mnps", states, modes.coefficients)  # (m, n, p + 2, 6)
    inner, psi = fields[:, :, :-2], fields[:, :, -2:, PSI]
    flex = 0.5 * np.einsum("mnp,np->m", inner[..., M] ** 2, w / table.EI[:, None])
    if table.timoshenko:
        flex += 0.5 * np.einsum("mnp,np->m", inner[..., T] ** 2, w / table.kGS[:, None])
    if table.axially_rigid:
        axial = np.zeros(omega.size)
    else:
        axial = 0.5 * np.einsum("mnp,np->m", inner[..., N] ** 2, w / table.ES[:, None])
    for i, joint in enumerate(manipulator.joints):
        if joint.is_rigid or joint.stiffness == 0.0:
            continue
        before = 0.0 if i == 0 else psi[:, i - 1, 1]
        flex += 0.5 * joint.stiffness * (psi[:, i, 0] - before) ** 2
    total = axial + flex
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where((omega > 0) & (total > 0), axial / total, np.nan)
    return share
