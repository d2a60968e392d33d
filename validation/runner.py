"""Running solves for the studies: one task, one outcome; serially or on a process pool.

A study hands a list of tasks (:class:`SolveTask`, :class:`PostureSweepTask`) to a *runner*
(a function ``tasks -> outcomes``) and gets, in the same order, an outcome (a
:class:`~flexmodes.results.ModalResult`, a :class:`PostureSweepResult`) or a :class:`Failure`
for each. The studies never know whether the runner is serial or parallel; the command line
passes a pool runner (:func:`pool_runner`) that uses every core, advances the progress bar of
the stage running (:class:`Progress`) and solves each distinct task once even when several
studies ask for it.

The pool's workers end with their parent: each asks the kernel for SIGKILL when its parent
dies (Linux ``prctl(PR_SET_PDEATHSIG)``), ignores Ctrl-C (the parent handles it and ends
them), and a parent leaving the pool on an exception or Ctrl-C terminates them at once.
"""

from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from flexmodes.blas import one_blas_thread_in_children
from flexmodes.errors import SolverError
from flexmodes.model import Manipulator, Theory
from flexmodes.results import ModalResult
from flexmodes.solvers import solve
from flexmodes.text import printable


@dataclass(frozen=True)
class SolveTask:
    """One call of :func:`flexmodes.solvers.solve` (hashable: it is its own cache key).

    Attributes
    ----------
    manipulator : Manipulator
    solver : str
    theory : str
    modes : int
    elements : int or None
        Elements per link (``fem``, ``exudyn``); ``None`` is the solver's default.
    method : str or None
        Exact method (``analytic``); ``None`` is the default.
    """

    manipulator: Manipulator
    solver: str
    theory: Theory
    modes: int = 10
    elements: int | None = None
    method: str | None = None

    def execute(self) -> ModalResult:
        """Solve it."""
        return solve(
            self.manipulator,
            solver=self.solver,
            theory=self.theory,
            modes=self.modes,
            elements=self.elements,
            method=self.method,
        )

    def describe(self) -> str:
        """Which solver, theory and case."""
        mesh = "" if self.elements is None else f", {self.elements} elements/link"
        return (
            f"{self.solver} ({self.theory}{mesh}) on {self.manipulator.name!r} at "
            f"{', '.join(f'{a:g}' for a in self.manipulator.angles_deg)} deg"
        )


@dataclass(frozen=True)
class PostureSweepResult:
    """The exact frequencies of one manipulator in many postures.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (P, modes)
    elapsed_s : float
    """

    frequencies_hz: np.ndarray
    elapsed_s: float


@dataclass(frozen=True)
class PostureSweepTask:
    """One call of :func:`analytic.sweep` (frequencies only) on a block of postures.

    Attributes
    ----------
    manipulator : Manipulator
    angles_deg : tuple of tuple of float
        theta_2 ... theta_n of each posture, degrees.
    theory : str
    modes : int
    """

    manipulator: Manipulator
    angles_deg: tuple[tuple[float, ...], ...]
    theory: Theory
    modes: int
    solver: str = "analytic"
    elements: None = None

    def execute(self) -> PostureSweepResult:
        """Solve every posture."""
        import analytic

        start = time.perf_counter()
        f = analytic.sweep(
            self.manipulator, np.array(self.angles_deg), theory=self.theory, modes=self.modes
        )
        return PostureSweepResult(f, time.perf_counter() - start)

    def describe(self) -> str:
        """Which case and postures."""
        first, last = self.angles_deg[0], self.angles_deg[-1]
        return (
            f"analytic posture sweep ({self.theory}) on {self.manipulator.name!r}, "
            f"{len(self.angles_deg)} postures from {first} to {last} deg"
        )


Task = SolveTask | PostureSweepTask


@dataclass(frozen=True)
class Failure:
    """A task that raised instead of returning a result.

    Attributes
    ----------
    task : SolveTask
    kind : str
        ``"solver"`` for a :class:`~flexmodes.errors.SolverError` (the solver said it cannot),
        ``"error"`` for any other exception (a bug or a missing solver).
    message : str
        The exception's message, with its type for ``"error"``.
    elapsed_s : float
        Wall time until the failure, s.
    """

    task: Task
    kind: str
    message: str
    elapsed_s: float = 0.0

    def describe(self) -> str:
        """One line: which solver, theory and case failed, and why."""
        return f"{self.task.describe()}: {self.message}"


Outcome = ModalResult | PostureSweepResult | Failure
#: A runner: tasks in, one outcome per task out, in the same order.
Runner = Callable[[Sequence[Task]], list[Outcome]]


def run_task(task: Task) -> Outcome:
    """Run one task, turning any exception into a :class:`Failure`.

    Every exception is caught on purpose: one solver failing on one case must not lose the
    rest of a report; the failure is shown in it instead.
    """
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # a solver's AccuracyWarning is also in its result (Accuracy.warnings), which the
            # report shows; printed by a worker it would only tear the progress bar apart
            warnings.simplefilter("ignore")
            return task.execute()
    except SolverError as exc:
        return Failure(task, "solver", str(exc), time.perf_counter() - start)
    except Exception as exc:
        return Failure(task, "error", f"{type(exc).__name__}: {exc}", time.perf_counter() - start)


def serial_runner(progress: Progress | None = None) -> Runner:
    """A runner that solves in this process, each distinct task once."""
    cache: dict[Task, Outcome] = {}

    def run(tasks: Sequence[Task]) -> list[Outcome]:
        for task in dict.fromkeys(tasks):
            if task not in cache:
                cache[task] = run_task(task)
            if progress is not None:
                progress.step()
        return [cache[t] for t in tasks]

    return run


_PR_SET_PDEATHSIG = 1


def _end_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux only)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return
    if os.getppid() != parent:
        # the parent died before the request took effect: nobody is waiting for us
        os._exit(1)


def _worker_start(parent: int) -> None:
    """The pool's initializer: end with the parent, leave Ctrl-C to it, no stdout."""
    _end_with_parent(parent)
    # Ctrl-C reaches the whole process group; the parent alone handles it (and ends the
    # workers), so that no worker prints a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A solver library may print to the C-level stdout; in a worker that would tear the
    # progress bar apart, so the worker's stdout goes to /dev/null (stderr is kept).
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    sys.stdout = open(os.devnull, "w")  # lives as long as the worker


class Progress:
    """Progress bars on standard error: one per stage, each with a fixed total.

    A stage's total is set when it starts (what it plans at most, e.g. the solves of a
    study, the figures, the files) and never grows; a stage that needed fewer steps is
    completed when it ends.

    Parameters
    ----------
    enabled : bool
        Show bars (tqdm); ``False`` shows nothing.
    stream : text file, optional
        Default standard error.
    """

    def __init__(self, *, enabled: bool = True, stream: TextIO | None = None) -> None:
        self.enabled = enabled
        self.stream = stream
        self._bar: Any = None

    @contextmanager
    def stage(self, label: str, total: int, unit: str = "solve") -> Iterator[None]:
        """A stage of ``total`` steps named ``label``."""
        if not self.enabled or total <= 0:
            yield
            return
        from tqdm import tqdm

        self._bar = tqdm(
            total=max(0, int(total)),
            desc=printable(label),
            unit=unit,
            file=self.stream or sys.stderr,
            dynamic_ncols=True,
            leave=True,
        )
        try:
            yield
            self._bar.n = self._bar.total
            self._bar.refresh()
        finally:
            self._bar.close()
            self._bar = None

    def step(self, n: int = 1) -> None:
        """``n`` more steps of the stage running (never past its total)."""
        bar = self._bar
        if bar is not None:
            n = min(n, max(0, bar.total - bar.n))
            if n:
                bar.update(n)


def _terminate(executor: ProcessPoolExecutor) -> None:
    """End the pool's workers now (on Ctrl-C or an error; the results are not wanted).

    ``ProcessPoolExecutor`` has no public way to end busy workers before Python 3.14
    (``terminate_workers``); its process table is read directly.
    """
    processes = dict(getattr(executor, "_processes", None) or {})
    for p in processes.values():
        if p.is_alive():
            p.terminate()
    executor.shutdown(wait=False, cancel_futures=True)
    for p in processes.values():
        p.join(timeout=5)
        if p.is_alive():  # pragma: no cover - a worker ignoring SIGTERM
            p.kill()


@contextmanager
def pool_runner(*, jobs: int, progress: Progress | None = None) -> Iterator[Runner]:
    """A runner on a pool of ``jobs`` worker processes.

    Parameters
    ----------
    jobs : int
        Worker processes (>= 1); 1 solves in this process (no pool).
    progress : Progress, optional
        Advanced by one step per task done.

    Yields
    ------
    Runner
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1; got {jobs!r}")
    if jobs == 1:
        yield serial_runner(progress)
        return
    cache: dict[Task, Outcome] = {}
    with one_blas_thread_in_children():
        executor = ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_start,
            initargs=(os.getpid(),),
        )

    def step() -> None:
        if progress is not None:
            progress.step()

    def run(tasks: Sequence[Task]) -> list[Outcome]:
        todo = []
        for t in dict.fromkeys(tasks):
            if t in cache:
                step()
            else:
                todo.append(t)
        futures = {executor.submit(run_task, t): t for t in todo}
        for fut in as_completed(futures):
            cache[futures[fut]] = fut.result()
            step()
        return [cache[t] for t in tasks]

    try:
        with one_blas_thread_in_children():
            # spawn the workers now, while the environment says one BLAS thread
            list(executor.map(math.isfinite, range(jobs)))
        yield run
    except BaseException:
        _terminate(executor)
        raise
    executor.shutdown(wait=True, cancel_futures=True)
