"""The seed paper's method: the natural frequencies are the roots of det M(omega), M the
block characteristic matrix of the chain (:mod:`analytic.paper.matrix`), found by a
sign-and-size scan with a close-pair search and refined by Chandrupatla's iteration
(:mod:`analytic.paper.roots`)."""

from __future__ import annotations

import math

from analytic.paper.matrix import characteristic_matrix, make_plan
from analytic.paper.roots import find_modes
from analytic.request import check_rtol
from analytic.shapes import ExactModes
from flexmodes.model import Manipulator, check_modes, check_theory


def natural_modes(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    oversampling: float = 1.0,
    decouple: bool = True,
    rtol: float = 1e-12,
) -> ExactModes:
    """The ``modes`` lowest natural frequencies from the roots of det M(omega).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        Number of lowest modes, >= 1; a pin's rigid-body mode counts (omega = 0.0).
    oversampling : float
        Multiplies the density of the scan grid (1 is the default resolution, about six grid
        cells per expected root); > 0.
    decouple : bool
        Where every joint angle is a multiple of 180 degrees, search the axial and the bending
        determinants separately (exact: coincident axial and bending frequencies then come
        out as a double root with one vector of each kind). False searches the one
        determinant, which exercises the close-pair search; for testing.
    rtol : float
        Requested relative accuracy of the frequencies, in (0, 1e-2]: Chandrupatla's
        iteration narrows each bracket to 1e-3 of it (never below 4 ulps:
        :data:`analytic.paper.roots.REFINE_MARGIN`), so that the stated accuracy reaches
        rtol wherever the determinant's conditioning allows.

    Returns
    -------
    ExactModes
        ``omega`` (rad/s, ascending, pins' rigid-body modes exactly 0.0) and the basis
        coefficients; ``details`` holds ``accuracy`` (the estimated relative accuracy of
        each frequency, measured around its root: see
        :func:`analytic.paper.roots._accuracy`; 0 for a rigid-body mode, which is exact),
        ``probed_accuracy`` (what the probes around each root measured, before the floor at
        ``rtol``; 0 for rigid-body and multiple roots), ``elimination_error`` (the bound on
        what the LU factorisation of the determinant moves each root by, which no probe
        sees: :func:`analytic.paper.roots._elimination_error`; part of ``accuracy``),
        ``residuals`` (||M c|| / (||M||_2 ||c||) of each mode), ``max_residual``,
        ``multiplicities``, ``null_singular_value`` and ``next_singular_value`` (of the
        scaled matrix at each root: the null direction and the gap above it),
        ``decoupled`` (axial and bending searched apart), ``grid_points``, ``evaluations``
        (characteristic matrices formed),
        ``lowest_root_bound_rad_s`` (no root lies below it), ``suspect_windows`` and
        ``zoom_rounds`` (the close-pair search) and ``notes``.

    Raises
    ------
    ValueError
        For an unknown theory, ``modes`` < 1, ``oversampling`` <= 0 or ``rtol`` outside
        (0, 1e-2].
    flexmodes.errors.SolverError
        When a root or its null vector cannot be resolved.
    """
    check_theory(theory)
    check_modes(modes)
    if not (isinstance(oversampling, int | float) and math.isfinite(oversampling)):
        raise ValueError(f"oversampling must be a finite number > 0; got {oversampling!r}")
    if oversampling <= 0:
        raise ValueError(f"oversampling must be a finite number > 0; got {oversampling!r}")
    if not isinstance(decouple, bool):
        raise ValueError(f"decouple must be True or False; got {decouple!r}")
    check_rtol(rtol)
    plan = make_plan(manipulator, theory)
    return find_modes(
        plan, modes=modes, oversampling=float(oversampling), decouple=decouple, rtol=float(rtol)
    )


__all__ = ["characteristic_matrix", "natural_modes"]
