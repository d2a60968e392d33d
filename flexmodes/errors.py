"""The errors flexmodes raises on purpose and its warnings.

Errors: :class:`CaseError` (bad input, refused before any computation; exit status 2), its
subclasses :class:`OptionError` (an option or an impossible request) and :class:`BudgetError`
(a request over the memory budget), and :class:`SolverError` (a solver that cannot deliver;
exit status 1). Warnings: :class:`AccuracyWarning` (a solver that delivered, but not to the
accuracy it promises) and :class:`PlausibilityWarning` (an input outside the physical range
of structural materials and arms, solved as given).
"""

from __future__ import annotations


class CaseError(ValueError):
    """A case file (or command-line input) that is refused before any computation.

    The message names the file, the key path, what was found and what is allowed.

    Parameters
    ----------
    source : str
        File name (or ``"<command line>"``).
    key : str
        Key path such as ``links[1].section.thickness``; empty for the whole file.
    found : str
        What was found, already formatted.
    allowed : str
        What is allowed.
    """

    def __init__(self, source: str, key: str, found: str, allowed: str) -> None:
        self.source = source
        self.key = key
        self.found = found
        self.allowed = allowed
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: found {found}; allowed: {allowed}")

    def __reduce__(self):
        # rebuilt from its fields, not from args: errors cross process pools
        return (type(self), (self.source, self.key, self.found, self.allowed))

    def command_line_text(self) -> str:
        """The message as ``flexmodes`` prints it (options spelt as flags)."""
        return str(self)


def flag(option: str) -> str:
    """The command-line flag of a keyword argument: ``memory_budget`` -> ``--memory-budget``."""
    return "--" + option.replace("_", "-")


class OptionError(CaseError):
    """An option refused: a keyword argument of :func:`flexmodes.solvers.solve` (a flag of
    ``flexmodes solve``) out of its range, or a request that a solver cannot honour for this
    model (for example more modes than its mesh has degrees of freedom).

    Solvers raise it, rather than a bare ``ValueError``, for an impossible request: the
    command line then exits with status 2 (bad input) and not 1 (a solver failure).

    Parameters
    ----------
    option : str
        The keyword argument (``"modes"``, ``"elements"``, ...); its flag is
        :func:`flag` of it.
    found : str
        What was found, already formatted.
    allowed : str
        What is allowed.
    """

    def __init__(self, option: str, found: str, allowed: str) -> None:
        self.option = option
        super().__init__("options", option, found, allowed)

    def __reduce__(self):
        return (type(self), (self.option, self.found, self.allowed))

    def command_line_text(self) -> str:
        return f"<command line>: {flag(self.option)}: found {self.found}; allowed: {self.allowed}"


class BudgetError(OptionError):
    """A request whose estimated peak memory exceeds the budget, refused before allocation.

    Parameters
    ----------
    options : sequence of (str, object)
        The keyword arguments that drive the estimate, with their values (``("modes",
        1000000000)``, ``("elements", 5000)``, ``("method", "paper")``); empty when the model
        itself needs more than the budget at the smallest request.
    needed : int
        Estimated peak memory, bytes.
    budget : int
        The budget, bytes.
    subject : str
        What needs the memory when ``options`` is empty, e.g. ``"the 200-link case
        'boom' with solver exudyn at 1 mode"``.
    """

    def __init__(
        self,
        options: tuple[tuple[str, object], ...],
        needed: int,
        budget: int,
        subject: str = "",
    ) -> None:
        self.options = tuple((str(k), v) for k, v in options)
        self.needed = int(needed)
        self.budget = int(budget)
        self.subject = subject
        found = f"a request for about {format_bytes(needed)} of memory"
        allowed = f"at most the budget, {format_bytes(budget)}"
        super().__init__(self.options[0][0] if self.options else "memory_budget", found, allowed)
        self.args = (self._text(python=True),)

    def __reduce__(self):
        return (type(self), (self.options, self.needed, self.budget, self.subject))

    def _text(self, *, python: bool) -> str:
        if not self.options:
            what = self.subject or "the request"
        elif python:
            what = ", ".join(f"{k}={v!r}" for k, v in self.options)
        else:
            what = " with ".join(f"{flag(k)} {v}" for k, v in self.options)
        knob = "memory_budget=" if python else "--memory-budget"
        return (
            f"{what} needs about {format_bytes(self.needed)} of memory; the budget is "
            f"{format_bytes(self.budget)} ({knob})"
        )

    def __str__(self) -> str:
        return self._text(python=True)

    def command_line_text(self) -> str:
        return self._text(python=False)


class TimeBudgetError(OptionError):
    """A request whose estimated run time exceeds the time budget, refused before it starts.

    Parameters
    ----------
    options : sequence of (str, object)
        The keyword arguments of the request, with their values (``("modes", 2000)``).
    where : str
        The solver and case, e.g. ``"with solver fem on the 10-link case"``.
    needed, budget : float
        Estimated time and the budget, seconds.
    """

    def __init__(
        self, options: tuple[tuple[str, object], ...], where: str, needed: float, budget: float
    ) -> None:
        self.options = tuple((str(k), v) for k, v in options)
        self.where = where
        self.needed = float(needed)
        self.budget = float(budget)
        super().__init__(
            "time_budget",
            f"a request for about {format_seconds(needed)}",
            f"at most the budget, {format_seconds(budget)}",
        )
        self.args = (self._text(python=True),)

    def __reduce__(self):
        return (type(self), (self.options, self.where, self.needed, self.budget))

    def _text(self, *, python: bool) -> str:
        if python:
            what = ", ".join(f"{k}={v!r}" for k, v in self.options)
        else:
            what = " ".join(f"{flag(k)} {v}" for k, v in self.options)
        knob = "time_budget=" if python else "--time-budget"
        return (
            f"{what} {self.where} needs about {format_seconds(self.needed)} (an estimate on "
            f"one core); the time budget is {format_seconds(self.budget)} ({knob}; inf: no "
            "limit)"
        )

    def __str__(self) -> str:
        return self._text(python=True)

    def command_line_text(self) -> str:
        return self._text(python=False)


def format_seconds(seconds: float) -> str:
    """``seconds`` for people: "40 s", "15 min", "2.5 h"."""
    if seconds >= 3600:
        return f"{seconds / 3600:.2g} h"
    if seconds >= 120:
        return f"{seconds / 60:.0f} min"
    return f"{seconds:.2g} s"


def format_bytes(n_bytes: float) -> str:
    """``n_bytes`` for people, in decimal units: "4032 TB", "120 GB", "1.5 GB", "340 MB"."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= size:
            value = n_bytes / size
            return f"{value:.0f} {unit}" if value >= 10 else f"{value:.2g} {unit}"
    return f"{n_bytes:.0f} bytes"


class SolverError(RuntimeError):
    """A solver that could not deliver what was asked.

    Parameters
    ----------
    solver : str
        ``"analytic"``, ``"fem"`` or ``"exudyn"``.
    reason : str
        Why, in words a user can act on.
    mode : int, optional
        1-based number of the mode concerned, if one is.
    """

    def __init__(self, solver: str, reason: str, mode: int | None = None) -> None:
        self.solver = solver
        self.mode = mode
        self.reason = reason
        at = f" (mode {mode})" if mode is not None else ""
        super().__init__(f"solver {solver}{at}: {reason}")

    def __reduce__(self):
        return (type(self), (self.solver, self.reason, self.mode))


class AccuracyWarning(UserWarning):
    """A solver delivered, but its estimate of a mode's error exceeds what it promises.

    Issued with :func:`warnings.warn` by the solvers (which never print); the command line
    shows each on standard error, and the result's :class:`~flexmodes.results.Accuracy`
    carries the same text.

    Parameters
    ----------
    solver : str
        ``"analytic"``, ``"fem"`` or ``"exudyn"``.
    reason : str
        What is wrong and what to do (more elements, the exact solver, ...).
    modes : sequence of int, optional
        1-based numbers of the modes concerned.
    """

    def __init__(self, solver: str, reason: str, modes: tuple[int, ...] = ()) -> None:
        self.solver = solver
        self.reason = reason
        self.modes = tuple(int(m) for m in modes)
        if not self.modes:
            at = ""
        elif len(self.modes) == 1:
            at = f" (mode {self.modes[0]})"
        else:
            at = f" (modes {', '.join(str(m) for m in self.modes)})"
        super().__init__(f"solver {solver}{at}: {reason}")

    def __reduce__(self):
        return (type(self), (self.solver, self.reason, self.modes))


class PlausibilityWarning(UserWarning):
    """An input outside the physical range of structural materials and arms.

    The case is solved as given (the value is not refused): the warning names the key, what
    was found, the plausible range and the likely unit mistake. The case loader issues it
    with :func:`warnings.warn` (:func:`flexmodes.cases.load_case`) or returns it
    (:func:`flexmodes.cases.read_case`); ``flexmodes solve`` and ``flexmodes check`` print
    each as one line on standard error.

    Parameters
    ----------
    source : str
        The file name (or ``"<model>"`` for a manipulator built in Python).
    key : str
        Key path such as ``material.youngs_modulus`` or ``links[0]``.
    found : str
        What was found, with its unit.
    plausible : str
        The plausible range, with its unit.
    hint : str
        The likely mistake, e.g. ``"210 looks like GPa (210 GPa = 2.1e+11 Pa)"``.
    """

    def __init__(self, source: str, key: str, found: str, plausible: str, hint: str) -> None:
        self.source = source
        self.key = key
        self.found = found
        self.plausible = plausible
        self.hint = hint
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: found {found}; plausible: {plausible}; {hint}")

    def __reduce__(self):
        return (type(self), (self.source, self.key, self.found, self.plausible, self.hint))
