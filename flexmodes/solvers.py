"""The solver registry: one entry point to the three solvers, each returning a
:class:`~flexmodes.results.ModalResult`.

The hub owns it, so that ``flexmodes solve`` and any user script reach every solver without
the validation harness; each solver package is imported only when it is asked for. The
harness and the command line reach the solvers only through :func:`solve`, so that every
comparison is a function of results and nothing else.
"""

from __future__ import annotations

from typing import Any

from numpy.linalg import LinAlgError

from flexmodes.budget import (
    DEFAULT_TIME_BUDGET,
    check_budget,
    check_memory_budget,
    check_time,
    check_time_budget,
    default_budget,
)
from flexmodes.errors import CaseError, OptionError, SolverError
from flexmodes.model import THEORIES, Manipulator, Theory
from flexmodes.results import SOLVERS, ModalResult

METHODS: tuple[str, ...] = ("dynamic-stiffness", "paper")


def _is_count(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int) and value >= 1


def _choices(values: tuple[str, ...]) -> str:
    return "one of " + ", ".join(values)


def check_options(
    *,
    solver: str,
    theory: Theory,
    modes: int,
    elements: int | None,
    method: str | None,
) -> None:
    """Refuse options that no model could make valid.

    Raises
    ------
    OptionError
        For an unknown solver, theory or method, ``modes`` or ``elements`` not an integer
        >= 1, ``method`` without the analytic solver, ``elements`` with it.
    """
    if solver not in SOLVERS:
        raise OptionError("solver", repr(solver), _choices(SOLVERS))
    if theory not in THEORIES:
        raise OptionError("theory", repr(theory), _choices(THEORIES))
    if not _is_count(modes):
        raise OptionError("modes", repr(modes), "an integer >= 1")
    if method is not None and solver != "analytic":
        raise OptionError("method", repr(method), "only with the analytic solver")
    if method is not None and method not in METHODS:
        raise OptionError("method", repr(method), _choices(METHODS))
    if elements is not None and solver == "analytic":
        raise OptionError("elements", repr(elements), "only with the fem or exudyn solver")
    if elements is not None and not _is_count(elements):
        raise OptionError("elements", repr(elements), "an integer >= 1 (elements per link)")


def solve(
    manipulator: Manipulator,
    *,
    solver: str = "analytic",
    theory: Theory = "timoshenko",
    modes: int = 10,
    elements: int | None = None,
    method: str | None = None,
    memory_budget: float | None = None,
    time_budget: float | None = None,
) -> ModalResult:
    """Natural frequencies and mode shapes of ``manipulator`` from one solver.

    The options are checked, then the request's peak memory and run time are estimated and
    the request refused if either exceeds its budget, all before the solver allocates
    anything.

    Parameters
    ----------
    manipulator : Manipulator
    solver : {"analytic", "fem", "exudyn"}
    theory : {"timoshenko", "euler-bernoulli", "inextensible"}
    modes : int
        Number of lowest modes, >= 1.
    elements : int, optional
        Elements per link (``fem`` and ``exudyn``); ``None`` takes the solver's default.
    method : {"dynamic-stiffness", "paper"}, optional
        Exact method (``analytic`` only); ``None`` takes the default.
    memory_budget : float, optional
        Largest estimated peak memory accepted, bytes (``math.inf``: no limit); ``None``
        takes :func:`flexmodes.budget.default_budget` (half the memory available now).
    time_budget : float, optional
        Largest estimated run time accepted, seconds (``math.inf``: no limit); ``None`` takes
        :data:`flexmodes.budget.DEFAULT_TIME_BUDGET` (an hour). The estimate is an order of
        magnitude on one core (:func:`flexmodes.budget.estimate_time`).

    Raises
    ------
    OptionError
        For an option out of range (:func:`check_options`) or a request the solver cannot
        honour for this model; a ``ValueError``.
    BudgetError
        When the estimated peak memory exceeds the budget (an :class:`OptionError`).
    TimeBudgetError
        When the estimated run time exceeds the time budget (an :class:`OptionError`).
    SolverError
        When the solver cannot deliver, including a model it cannot factor (numpy's
        ``LinAlgError``, an overflow, or a ``ValueError`` raised inside the solver that is
        not an :class:`OptionError`).

    Examples
    --------
    >>> from flexmodes import Joint, Link, Manipulator, Material, Rectangle
    >>> steel = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
    >>> link = Link(length=1.0, material=steel, section=Rectangle(width=0.02, thickness=0.01))
    >>> arm = Manipulator(name="cantilever", links=(link,), joints=(Joint(),))
    >>> import math
    >>> beta_1 = 1.8751040687  # first root of 1 + cos(b) cosh(b) = 0
    >>> f_1 = beta_1**2 / (2 * math.pi * link.length**2) * math.sqrt(link.EI / link.rhoS)
    >>> from flexmodes.solvers import solve
    >>> for name in ("analytic", "fem", "exudyn"):
    ...     f = solve(arm, solver=name, theory="euler-bernoulli", modes=1).frequencies_hz[0]
    ...     print(f"{name:8s} {f:.6f} Hz")
    analytic 8.381903 Hz
    fem      8.381903 Hz
    exudyn   8.381913 Hz
    >>> print(f"closed form {f_1:.6f} Hz")
    closed form 8.381903 Hz
    """
    check_options(solver=solver, theory=theory, modes=modes, elements=elements, method=method)
    budget = default_budget() if memory_budget is None else check_memory_budget(memory_budget)
    seconds = DEFAULT_TIME_BUDGET if time_budget is None else check_time_budget(time_budget)
    try:
        check_budget(
            manipulator,
            solver=solver,
            theory=theory,
            modes=modes,
            elements=elements,
            method=method,
            budget=budget,
        )
        check_time(
            manipulator,
            solver=solver,
            theory=theory,
            modes=modes,
            elements=elements,
            method=method,
            budget=seconds,
        )
        return _dispatch(
            manipulator, solver=solver, theory=theory, modes=modes, elements=elements, method=method
        )
    except (CaseError, SolverError):
        raise
    except LinAlgError as exc:
        # a ValueError to numpy, but the solver breaking down on this model, not bad input
        raise SolverError(solver, f"numerical breakdown on this model: {exc}") from exc
    except (ValueError, ArithmeticError) as exc:
        # raised inside the solver, past the option checks: the model is one the solver
        # cannot factor or represent (e.g. moduli of 1e-300 or 1e300), not a bad option
        what = "" if isinstance(exc, ValueError) else f"{type(exc).__name__}: "
        raise SolverError(solver, f"cannot solve this model: {what}{exc}") from exc


def _dispatch(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: Theory,
    modes: int,
    elements: int | None,
    method: str | None,
) -> ModalResult:
    if solver == "analytic":
        import analytic

        kwargs: dict[str, Any] = {} if method is None else {"method": method}
        return analytic.solve(manipulator, theory=theory, modes=modes, **kwargs)
    kwargs = {} if elements is None else {"elements": elements}
    if solver == "fem":
        try:
            import fem
        except ImportError as exc:  # pragma: no cover - a broken install
            raise SolverError("fem", f"the fem package cannot be imported ({exc})") from None
        return fem.solve(manipulator, theory=theory, modes=modes, **kwargs)
    try:
        from fem import exudyn_model
    except ImportError as exc:
        raise SolverError(
            "exudyn", f"the exudyn model builder cannot be imported ({exc})"
        ) from None
    return exudyn_model.solve(manipulator, theory=theory, modes=modes, **kwargs)
