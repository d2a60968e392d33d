"""The memory budget of a solve: a request is estimated and refused before anything is
allocated when its peak memory would exceed the budget.

The default budget is :data:`DEFAULT_FRACTION` of the memory available when the solve starts:
the smaller of the machine's available memory (``MemAvailable`` of ``/proc/meminfo``) and,
under an address-space limit (``ulimit -v``, ``RLIMIT_AS``), the room left below that limit.
:func:`flexmodes.solvers.solve` takes ``memory_budget=`` (bytes) and ``flexmodes solve``
``--memory-budget GB`` to set another; there is no global setting.

Each solver package estimates its own peak (``analytic.memory_estimate``,
``fem.memory_estimate``, ``fem.exudyn_model.memory_estimate``, bytes); this module adds what
the hub allocates for the result (:func:`result_memory`) and, when the sum is over the
budget, names the option that drives it (:func:`check_budget`).

The run time is bounded the same way: each package's ``time_estimate`` (seconds on one core,
an order of magnitude from constants that are upper values of measured times) against
``time_budget=`` (default :data:`DEFAULT_TIME_BUDGET`, an hour; :func:`check_time`).
"""

from __future__ import annotations

import os
import resource
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from flexmodes.errors import BudgetError, OptionError, TimeBudgetError
from flexmodes.model import STATIONS_PER_LINK, Manipulator, Theory

#: Share of the available memory (or address space) a solve may use by default. Half leaves
#: room for the interpreter, the libraries and whatever else runs on the machine.
DEFAULT_FRACTION = 0.5

#: Budget when neither the available memory nor an address-space limit can be read, bytes.
FALLBACK_BUDGET = 2 * 10**9

#: Peak copies of the mode-shape array that building a result makes (local displacements in,
#: global displacements, their normalised copy, the stored array).
RESULT_COPIES = 4

Estimator = Callable[..., int]


def _meminfo_bytes(field: str, path: Path = Path("/proc/meminfo")) -> int | None:
    try:
        with path.open() as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def available_memory() -> int | None:
    """Memory available to new allocations without swapping, bytes (``MemAvailable``; the
    free physical pages where that is not reported); ``None`` if unknown."""
    avail = _meminfo_bytes("MemAvailable")
    if avail is not None:
        return avail
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def address_space_room() -> int | None:
    """Room left below the soft address-space limit (``RLIMIT_AS``): the limit minus the
    process's present virtual size, bytes; ``None`` without a limit."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    size = _meminfo_bytes("VmSize", Path("/proc/self/status"))
    return max(0, soft - (size or 0))


def default_budget(*, fraction: float = DEFAULT_FRACTION) -> int:
    """The default memory budget, bytes: ``fraction`` of the smaller of
    :func:`available_memory` and :func:`address_space_room`; :data:`FALLBACK_BUDGET` when
    neither is known."""
    known = [v for v in (available_memory(), address_space_room()) if v is not None]
    if not known:
        return FALLBACK_BUDGET
    return int(fraction * min(known))


def check_memory_budget(memory_budget: Any) -> float:
    """Return ``memory_budget`` (bytes) if it is a number > 0 (``math.inf``: no limit), else
    raise :class:`~flexmodes.errors.OptionError`."""
    ok = (
        not isinstance(memory_budget, bool)
        and isinstance(memory_budget, int | float)
        and memory_budget > 0  # NaN fails this too
    )
    if not ok:
        raise OptionError(
            "memory_budget",
            repr(memory_budget),
            "a number of bytes > 0 (math.inf for no limit; on the command line GB)",
        )
    return float(memory_budget)


def result_memory(manipulator: Manipulator, *, modes: int) -> int:
    """Peak bytes the hub allocates to build the result of ``modes`` modes: the mode shapes,
    ``modes`` x 21 n stations x 2 components of float64, :data:`RESULT_COPIES` times."""
    stations = STATIONS_PER_LINK * manipulator.n_links
    return RESULT_COPIES * modes * stations * 2 * 8


def solver_estimator(solver: str, name: str = "memory_estimate") -> Estimator | None:
    """The ``memory_estimate`` (or ``name``) of ``solver``'s package, or ``None`` if it has
    none or cannot be imported (the solve then says why)."""
    package: ModuleType
    try:
        if solver == "analytic":
            import analytic

            package = analytic
        elif solver == "fem":
            import fem

            package = fem
        else:
            from fem import exudyn_model

            package = exudyn_model
    except ImportError:
        return None
    return getattr(package, name, None)


def estimate_memory(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: Theory,
    modes: int,
    elements: int | None = None,
    method: str | None = None,
) -> int:
    """Estimated peak bytes of one solve: the solver's own estimate (0 when its package has
    no estimator) plus :func:`result_memory`."""
    estimator = solver_estimator(solver)
    own = 0
    if estimator is not None:
        if solver == "analytic":
            kwargs: dict[str, Any] = {} if method is None else {"method": method}
        else:
            kwargs = {"elements": elements}
        own = int(estimator(manipulator, theory=theory, modes=modes, **kwargs))
    return own + result_memory(manipulator, modes=modes)


def check_budget(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: Theory,
    modes: int,
    elements: int | None,
    method: str | None,
    budget: float,
) -> int:
    """Refuse a request whose estimated peak memory exceeds ``budget``; return the estimate.

    The refusal names the options that drive the estimate: the first of ``elements``,
    ``modes`` and ``method`` whose return to its smallest or default value (the solver's
    default mesh, 1 mode, the default method) brings the estimate within the budget; else
    all of them together; else the model itself.

    Raises
    ------
    BudgetError
        When the estimate exceeds ``budget``.
    """
    request: dict[str, Any] = {"modes": modes, "elements": elements, "method": method}
    need = estimate_memory(manipulator, solver=solver, theory=theory, **request)
    if need <= budget:
        return need
    smallest: dict[str, Any] = {"modes": 1, "elements": None, "method": None}
    moved = [k for k in ("elements", "modes", "method") if request[k] != smallest[k]]

    def need_at(reset: list[str]) -> int:
        trial = {**request, **{k: smallest[k] for k in reset}}
        return estimate_memory(manipulator, solver=solver, theory=theory, **trial)

    for k in moved:
        if need_at([k]) <= budget:
            raise BudgetError(((k, request[k]),), need, int(budget))
    least = need_at(moved) if moved else need
    if moved and least <= budget:
        raise BudgetError(tuple((k, request[k]) for k in moved), need, int(budget))
    mesh = "" if solver == "analytic" else " and the default mesh"
    subject = f"the {manipulator.n_links}-link case with solver {solver} at 1 mode{mesh}"
    raise BudgetError((), least, int(budget), subject)


#: Default time budget of a solve, seconds: an hour refuses only runaway requests (a mesh or
#: a mode count far beyond what the model needs), never a solve the estimate puts at minutes.
DEFAULT_TIME_BUDGET = 3600.0


def check_time_budget(time_budget: Any) -> float:
    """Return ``time_budget`` (seconds) if it is a number > 0 (``math.inf``: no limit), else
    raise :class:`~flexmodes.errors.OptionError`."""
    ok = (
        not isinstance(time_budget, bool)
        and isinstance(time_budget, int | float)
        and time_budget > 0  # NaN fails this too
    )
    if not ok:
        raise OptionError(
            "time_budget", repr(time_budget), "a number of seconds > 0 (inf: no limit)"
        )
    return float(time_budget)


def estimate_time(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: Theory,
    modes: int,
    elements: int | None = None,
    method: str | None = None,
) -> float:
    """Estimated run time of one solve on one core, seconds (0 when the solver's package has
    no ``time_estimate``): an order of magnitude, the packages' constants being upper values
    of the times measured on the reference machine (reports/memory/memory.md)."""
    estimator = solver_estimator(solver, "time_estimate")
    if estimator is None:
        return 0.0
    if solver == "analytic":
        kwargs: dict[str, Any] = {} if method is None else {"method": method}
    else:
        kwargs = {"elements": elements}
    return float(estimator(manipulator, theory=theory, modes=modes, **kwargs))


def check_time(
    manipulator: Manipulator,
    *,
    solver: str,
    theory: Theory,
    modes: int,
    elements: int | None,
    method: str | None,
    budget: float,
) -> float:
    """Refuse a request whose estimated run time exceeds ``budget`` seconds; return the
    estimate.

    Raises
    ------
    TimeBudgetError
        When the estimate exceeds ``budget``.
    """
    need = estimate_time(
        manipulator, solver=solver, theory=theory, modes=modes, elements=elements, method=method
    )
    if need <= budget:
        return need
    options: list[tuple[str, object]] = [("modes", modes)]
    if elements is not None:
        options.append(("elements", elements))
    if method is not None:
        options.append(("method", method))
    where = f"with solver {solver} on the {manipulator.n_links}-link case"
    raise TimeBudgetError(tuple(options), where, need, budget)
