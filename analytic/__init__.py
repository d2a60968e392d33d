"""Exact solutions of the manipulator's link equations.

:func:`solve` is the entry point. Two methods, which check each other:

- ``"dynamic-stiffness"`` (default): exact member dynamic stiffness matrices assembled in the
  global frame, Wittrick-Williams counting to bracket every natural frequency, refinement to
  near machine precision (:mod:`analytic.dynamic_stiffness`).
- ``"paper"``: the block characteristic matrix M(omega) of the seed paper, whose determinant's
  roots are the natural frequencies (:mod:`analytic.paper`).

Both describe the link fields in the bounded basis of :mod:`analytic.member.basis`, run on the arm
expressed in its own units (:mod:`analytic.units`), state the accuracy of every root measured
around it (:mod:`analytic.probes`; :func:`solve` puts it in the result's ``accuracy`` and
warns where it exceeds ``rtol``), and hold memory linear in the number of modes
(:func:`memory_estimate`).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from analytic import linalg
from analytic.request import DEFAULT_RTOL, METHODS, check_request, check_rtol
from analytic.shapes import ExactModes, axial_energy_fraction, sample_modes
from analytic.stiffness_sweep import sweep_stiffness
from analytic.units import Scaled, scaled
from flexmodes.blas import one_blas_thread
from flexmodes.errors import AccuracyWarning
from flexmodes.model import Manipulator
from flexmodes.results import Accuracy, ModalResult, make_result

__all__ = [
    "DEFAULT_RTOL",
    "METHODS",
    "accuracy_of",
    "memory_estimate",
    "natural_modes",
    "solve",
    "sweep",
    "sweep_stiffness",
    "time_estimate",
]


def _check(theory: str, modes: int, method: str, rtol: float) -> None:
    check_request(theory, modes, method)
    check_rtol(rtol)


def _runner(method: str):
    if method == "paper":
        from analytic.paper import natural_modes as run
    else:
        from analytic.dynamic_stiffness import natural_modes as run
    return run


def _prepare(method: str) -> None:
    """What a first call in a process does besides solving, done before a solve's clock
    starts: import the method's modules and make the BLAS controllers (a scan of the loaded
    libraries, about 10 ms)."""
    import numpy.ma  # noqa: F401 - np.unique imports it on its first call (numpy >= 2.3)

    _runner(method)
    if method == "paper":
        import analytic.paper.roots
    else:
        import analytic.dynamic_stiffness  # noqa: F401 - imported by the method's first call
    linalg.blas_controller()


def natural_modes(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    method: str = "dynamic-stiffness",
    rtol: float = DEFAULT_RTOL,
) -> ExactModes:
    """The ``modes`` lowest natural frequencies and member coefficients, without shapes.

    See :func:`solve` for the parameters. The frequencies are those of the arm expressed in
    its own units (:func:`analytic.units.scaled`), converted back: the same to rounding,
    and free of overflow at any scale; the coefficients (in the basis of
    :func:`analytic.member.basis.member_states`, whose functions scale with the units) are the
    same in either.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import analytic
    >>> found = analytic.natural_modes(arm, theory="euler-bernoulli", modes=2)
    >>> print(f"{found.omega[1] / found.omega[0]:.4f}")  # (beta_2 / beta_1)^2
    6.2669
    """
    _check(theory, modes, method, rtol)
    units = scaled(manipulator, theory)
    return _in_si(_solve_scaled(units, theory, modes, method, rtol), units)


def _solve_scaled(units: Scaled, theory: str, modes: int, method: str, rtol: float):
    with one_blas_thread(), np.errstate(all="ignore"):
        # (every floating-point exception of the kernels is handled where it can occur: a
        # trial frequency on a pole is stepped off, an overflowing ratio is a NaN the callers
        # test for; none is the user's concern)
        return _runner(method)(units.manipulator, theory=theory, modes=modes, rtol=rtol)


def _in_si(found: ExactModes, units: Scaled) -> ExactModes:
    """Exact modes of the scaled arm as those of the original: frequencies over the time
    unit (and the one detail in rad/s)."""
    details = dict(found.details)
    bound = details.get("lowest_root_bound_rad_s")
    if bound is not None:
        details["lowest_root_bound_rad_s"] = float(units.frequency(bound))
    return ExactModes(
        omega=units.frequency(found.omega), coefficients=found.coefficients, details=details
    )


def sweep(
    manipulator: Manipulator,
    angles,
    *,
    theory: str = "timoshenko",
    modes: int = 6,
    method: str = "dynamic-stiffness",
    rtol: float = DEFAULT_RTOL,
) -> np.ndarray:
    """Natural frequencies of ``manipulator`` in many postures (a posture map).

    Parameters
    ----------
    manipulator : Manipulator
    angles : array_like, shape (P, n - 1)
        theta_2 ... theta_n of each posture, degrees.
    theory, modes, method, rtol
        As in :func:`solve`.

    Returns
    -------
    ndarray, shape (P, modes)
        The ``modes`` lowest natural frequencies of each posture, Hz.

    Notes
    -----
    The posture-independent work (argument checks, BLAS thread limit, the member table) is
    done once. The dynamic-stiffness method then searches batches of postures together
    (:func:`analytic.dynamic_stiffness.sweep_frequencies`); the paper method calls its
    ``natural_modes`` posture by posture. No shapes. Spread a large map over processes by
    splitting ``angles``.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))

    Two such links, the elbow at +-30 and 90 degrees; mirror postures have equal frequencies:

    >>> import analytic
    >>> two = Manipulator(name="two links", links=(link, link), joints=(Joint(), Joint()))
    >>> f = analytic.sweep(two, [[30.0], [-30.0], [90.0]], modes=2)
    >>> f.round(4)
    array([[ 2.1597, 11.6983],
           [ 2.1597, 11.6983],
           [ 2.7934,  7.6058]])
    """
    _check(theory, modes, method, rtol)
    a = np.asarray(angles, dtype=float)
    want = manipulator.n_links - 1
    if a.ndim != 2 or a.shape[1] != want or not np.all(np.isfinite(a)):
        raise ValueError(
            f"angles must be a finite array of shape (P, {want}) (theta_2 ... theta_n in "
            f"degrees); got shape {a.shape}"
        )
    units = scaled(manipulator, theory)
    if method == "dynamic-stiffness":
        from analytic.dynamic_stiffness import sweep_frequencies

        with one_blas_thread(), np.errstate(all="ignore"):  # also scipy's BLAS once loaded
            omega = sweep_frequencies(units.manipulator, a, theory=theory, modes=modes, rtol=rtol)
        return units.frequency(omega) / (2.0 * math.pi)
    run = _runner(method)
    out = np.empty((a.shape[0], modes))
    with one_blas_thread(), np.errstate(all="ignore"):
        for p, row in enumerate(a):
            arm = units.manipulator.with_angles(row.tolist())
            out[p] = run(arm, theory=theory, modes=modes, rtol=rtol).omega
    return units.frequency(out) / (2.0 * math.pi)


def solve(
    manipulator: Manipulator,
    *,
    theory: str = "timoshenko",
    modes: int = 10,
    method: str = "dynamic-stiffness",
    rtol: float = DEFAULT_RTOL,
) -> ModalResult:
    """Exact natural frequencies and mode shapes of ``manipulator``.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        How many of the lowest natural frequencies, >= 1 (repeated roots repeated).
    method : {"dynamic-stiffness", "paper"}
    rtol : float
        Relative tolerance of the root refinement, in (0, 1e-2] (default 1e-12); below
        about 1e-15 each method stops at the rounding level of its determinant.

    Returns
    -------
    ModalResult
        ``solver="analytic"``; frequencies in Hz; mode shapes at the common stations;
        ``accuracy`` (:func:`accuracy_of`): ``promised`` is ``rtol``, ``frequency_error`` the
        estimated relative error of each frequency, measured around its root (0 for a
        rigid-body mode, which is exact).

    Raises
    ------
    ValueError
        For an unknown theory or method, ``modes`` < 1 or ``rtol`` outside (0, 1e-2].
    flexmodes.errors.SolverError
        When a mode cannot be resolved.

    Warns
    -----
    flexmodes.errors.AccuracyWarning
        When the estimated error of some frequency exceeds ``rtol`` (the same text is in
        ``accuracy.warnings``).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))

    The clamped steel strip against the Euler-Bernoulli closed form:

    >>> import math
    >>> beta_1 = 1.8751040687  # first root of 1 + cos(b) cosh(b) = 0
    >>> f_1 = beta_1**2 / (2 * math.pi * link.length**2) * math.sqrt(link.EI / link.rhoS)
    >>> import analytic
    >>> result = analytic.solve(arm, theory="euler-bernoulli", modes=2)
    >>> print(f"{result.frequencies_hz[0]:.9f} Hz, closed form {f_1:.9f} Hz")
    8.381902544 Hz, closed form 8.381902544 Hz
    >>> result.shapes.shape  # (modes, 21 stations a link, x and y)
    (2, 21, 2)
    """
    _check(theory, modes, method, rtol)
    # elapsed_s measures the solve only: the imports and set-up of a first call are made
    # before the clock starts, and a module deferred to first use is left out
    _prepare(method)
    imports = linalg.IMPORT_TIME.seconds
    start = time.perf_counter()
    units = scaled(manipulator, theory)
    own = _solve_scaled(units, theory, modes, method, rtol)
    with one_blas_thread(), np.errstate(all="ignore"):
        # the shapes in the arm's own units too (the common stations scale with them; the
        # shapes are normalised, the energy shares dimensionless)
        u, v = sample_modes(units.manipulator, theory, own)
        fraction = axial_energy_fraction(units.manipulator, theory, own)
    found = _in_si(own, units)
    accuracy, issued = _accuracy(found, method, rtol)
    elapsed = time.perf_counter() - start - (linalg.IMPORT_TIME.seconds - imports)
    for warning in issued:
        warnings.warn(warning, stacklevel=2)
    return make_result(
        manipulator,
        solver="analytic",
        theory=theory,
        frequencies_hz=found.omega / (2.0 * math.pi),
        u_local=u,
        v_local=v,
        elapsed_s=elapsed,
        axial_energy_fraction=fraction,
        details={"method": method, "rtol": rtol, **found.details},
        accuracy=accuracy,
    )


#: Bytes of a solve that do not depend on the request: the arrays every solve makes (the
#: plan, the members' tables, the result) beyond the interpreter and its imports.
BASE_BYTES = 24 * 2**20


def memory_estimate(
    manipulator: Manipulator, *, theory: str, modes: int, method: str = "dynamic-stiffness"
) -> int:
    """Estimated peak memory of ``solve(manipulator, theory=theory, modes=modes,
    method=method)``, bytes, beyond the interpreter and the imported libraries.

    Linear in the number of modes and (for the dynamic-stiffness method) links: every array
    whose size grows with the mode count is formed in chunks of bounded size
    (:data:`analytic.dynamic_stiffness.roots.CHUNK_BYTES`, :data:`analytic.paper.roots.CHUNK_BYTES`,
    :data:`analytic.shapes.CHUNK_BYTES`), and no matrix has the square of the mode count as
    its size. The paper method holds at least one 6 n x 6 n characteristic matrix with its
    work copies (80 (6 n)^2 bytes: 115 MB for 200 links). Never below the measured peaks of
    tests/analytic/test_memory.py and at most twice them plus 300 MB (the work chunks are
    counted at their full budget, which small requests do not fill).

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        >= 1.
    method : {"dynamic-stiffness", "paper"}

    Returns
    -------
    int
        Bytes.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import analytic
    >>> for modes in (6, 2000):
    ...     peak = analytic.memory_estimate(arm, theory="timoshenko", modes=modes)
    ...     print(f"{modes} modes: {peak / 2**20:.0f} MiB")
    6 modes: 90 MiB
    2000 modes: 185 MiB
    """
    check_request(theory, modes, method)
    from analytic import shapes

    n = manipulator.n_links
    if method == "paper":
        # imported here only: the paper method's module imports scipy.optimize
        from analytic.paper import roots as paper_roots

        search = paper_roots.memory_bytes(n, modes)
    else:
        from analytic.dynamic_stiffness import DENSE_DOFS
        from analytic.dynamic_stiffness import roots as ds_roots

        per_link = 2 if theory == "inextensible" else 3
        elastic = sum(1 for j in manipulator.joints if not j.is_rigid)
        n_dofs = per_link * n + elastic
        search = ds_roots.memory_bytes(n, n_dofs, modes, n_dofs <= DENSE_DOFS)
    return int(BASE_BYTES + search + shapes.memory_bytes(n, modes))


#: Seconds a solve of the dynamic-stiffness method takes per mode and link: about twice the
#: measured 0.9e-3 to 1.6e-3 (three-link arm at 10 modes to a ten-link chain at 2000 modes and
#: a 200-link chain; one core of the 2-core reference machine, reports/memory/memory.md).
DS_SECONDS_PER_MODE_LINK = 3e-3
#: The paper method: per mode, a term linear in the links and the dense determinants'
#: cubic one (measured: ten links, 500 modes 8 s; 200 links, 10 modes over 12 minutes).
PAPER_SECONDS_PER_MODE_LINK = 3e-3
PAPER_SECONDS_PER_MODE_LINK3 = 1.5e-5
#: Seconds of any solve (planning, result), measured 10-30 ms.
BASE_SECONDS = 0.05


def time_estimate(
    manipulator: Manipulator,
    *,
    theory: str,
    modes: int,
    method: str = "dynamic-stiffness",
) -> float:
    """Estimated wall time of :func:`solve` with these arguments on one core, seconds.

    An order of magnitude for refusing runaway requests before they start, not a
    prediction: the constants are upper values of the times measured on the 2-core reference
    machine (python -m benchmarks.memory), so a faster machine does better and a loaded one
    may do worse.

    Parameters
    ----------
    manipulator : Manipulator
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
    method : {"dynamic-stiffness", "paper"}

    Returns
    -------
    float
        Seconds.

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import analytic
    >>> print(f"{analytic.time_estimate(arm, theory='timoshenko', modes=2000):.0f} s")
    6 s
    """
    check_request(theory, modes, method)
    n = manipulator.n_links
    if method == "paper":
        per_mode = PAPER_SECONDS_PER_MODE_LINK * n + PAPER_SECONDS_PER_MODE_LINK3 * n**3
    else:
        per_mode = DS_SECONDS_PER_MODE_LINK * n
    return BASE_SECONDS + modes * per_mode


def accuracy_of(found: ExactModes, *, method: str, rtol: float) -> Accuracy:
    """The accuracy statement of exact modes: each frequency's estimated relative error
    (``found.details["accuracy"]``) against the promised ``rtol``.

    Where some estimate exceeds ``rtol`` the statement carries one warning line naming
    those modes (an :class:`~flexmodes.errors.AccuracyWarning`'s text; :func:`solve` also
    issues it).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import analytic
    >>> found = analytic.natural_modes(arm, theory="euler-bernoulli", modes=3)
    >>> statement = analytic.accuracy_of(found, method="dynamic-stiffness", rtol=1e-12)
    >>> statement.met, bool(statement.frequency_error.max() < 1e-14), statement.warnings
    (True, True, ())
    """
    return _accuracy(found, method, rtol)[0]


def _accuracy(found: ExactModes, method: str, rtol: float) -> tuple[Accuracy, list]:
    error = np.asarray(found.details["accuracy"], dtype=float)
    over = np.flatnonzero(error > rtol)
    issued: list[AccuracyWarning] = []
    if over.size:
        other = "paper" if method == "dynamic-stiffness" else "dynamic-stiffness"
        reason = (
            f"estimated relative frequency error up to {float(error[over].max()):.1e} "
            f"exceeds the requested rtol {rtol:g}: rounding in the {method} method's "
            f"determinant blurs these roots (a stiffness or mass contrast its coordinates "
            f"cannot carry); the {other} method is an independent check"
        )
        issued.append(AccuracyWarning("analytic", reason, tuple(int(k) + 1 for k in over)))
    accuracy = Accuracy(
        promised=rtol,
        frequency_error=error,
        backward_error=None,
        warnings=tuple(str(w) for w in issued),
    )
    return accuracy, issued
