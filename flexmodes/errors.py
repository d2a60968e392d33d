"""The errors flexmodes raises on purpose (bad input, a solver that failed) and its warning
(a solver that delivered, but not to the accuracy it promises)."""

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
