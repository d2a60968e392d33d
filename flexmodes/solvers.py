"""The solver registry: one entry point to the three solvers, each returning a
:class:`~flexmodes.results.ModalResult`.

The hub owns it, so that ``flexmodes solve`` and any user script reach every solver without
the validation harness; each solver package is imported only when it is asked for. The
harness and the command line reach the solvers only through :func:`solve`, so that every
comparison is a function of results and nothing else.
"""

from __future__ import annotations

from flexmodes.errors import SolverError
from flexmodes.model import Manipulator, check_theory
from flexmodes.results import SOLVERS, ModalResult

METHODS: tuple[str, ...] = ("dynamic-stiffness", "paper")


def solve(
    manipulator: Manipulator,
    *,
    solver: str = "analytic",
    theory: str = "timoshenko",
    modes: int = 10,
    elements: int | None = None,
    method: str | None = None,
) -> ModalResult:
    """Natural frequencies and mode shapes of ``manipulator`` from one solver.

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

    Raises
    ------
    ValueError
        For an unknown solver, theory or method, or ``modes`` < 1.
    SolverError
        When the solver fails.
    """
    check_theory(theory)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(SOLVERS)}; got {solver!r}")
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1; got {modes!r}")
    if method is not None and solver != "analytic":
        raise ValueError(f"method applies to the analytic solver only; got solver {solver!r}")
    if elements is not None and solver == "analytic":
        raise ValueError("elements applies to the fem and exudyn solvers, not to analytic")
    if elements is not None and (
        isinstance(elements, bool) or not isinstance(elements, int) or elements < 1
    ):
        raise ValueError(f"elements must be an integer >= 1; got {elements!r}")
    if solver == "analytic":
        import analytic

        if method is not None and method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
        kwargs = {} if method is None else {"method": method}
        return analytic.solve(manipulator, theory=theory, modes=modes, **kwargs)
    if solver == "fem":
        try:
            import fem
        except ImportError as exc:  # pragma: no cover - a broken install
            raise SolverError("fem", f"the fem package cannot be imported ({exc})") from None
        kwargs = {} if elements is None else {"elements": elements}
        return fem.solve(manipulator, theory=theory, modes=modes, **kwargs)
    try:
        from fem import exudyn_model
    except ImportError as exc:
        raise SolverError(
            "exudyn", f"the exudyn model builder cannot be imported ({exc})"
        ) from None
    kwargs = {} if elements is None else {"elements": elements}
    return exudyn_model.solve(manipulator, theory=theory, modes=modes, **kwargs)
