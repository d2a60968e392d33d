"""Running solves for the studies: one task, one outcome; serially or on a process pool.

A study hands a list of :class:`SolveTask` to a *runner* (a function ``tasks -> outcomes``)
and gets, in the same order, a :class:`~flexmodes.results.ModalResult` or a :class:`Failure`
for each. The studies never know whether the runner is serial or parallel; the command line
passes a pool runner (:func:`pool_runner`) that uses both cores, shows a progress bar on
standard error and solves each distinct task once even when several studies ask for it.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass

from flexmodes.errors import SolverError
from flexmodes.model import Manipulator
from flexmodes.results import ModalResult
from flexmodes.solvers import solve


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
    theory: str
    modes: int = 10
    elements: int | None = None
    method: str | None = None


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

    task: SolveTask
    kind: str
    message: str
    elapsed_s: float = 0.0

    def describe(self) -> str:
        """One line: which solver, theory and case failed, and why."""
        t = self.task
        mesh = "" if t.elements is None else f", {t.elements} elements/link"
        return (
            f"{t.solver} ({t.theory}{mesh}) on {t.manipulator.name!r} at "
            f"{', '.join(f'{a:g}' for a in t.manipulator.angles_deg)} deg: {self.message}"
        )


Outcome = ModalResult | Failure
#: A runner: tasks in, one outcome per task out, in the same order.
Runner = Callable[[Sequence[SolveTask]], list[Outcome]]


def run_task(task: SolveTask) -> Outcome:
    """Solve one task, turning any exception into a :class:`Failure`.

    Every exception is caught on purpose: one solver failing on one case must not lose the
    rest of a report; the failure is shown in it instead.
    """
    start = time.perf_counter()
    try:
        return solve(
            task.manipulator,
            solver=task.solver,
            theory=task.theory,
            modes=task.modes,
            elements=task.elements,
            method=task.method,
        )
    except SolverError as exc:
        return Failure(task, "solver", str(exc), time.perf_counter() - start)
    except Exception as exc:
        return Failure(task, "error", f"{type(exc).__name__}: {exc}", time.perf_counter() - start)


def serial_runner() -> Runner:
    """A runner that solves in this process, each distinct task once."""
    cache: dict[SolveTask, Outcome] = {}

    def run(tasks: Sequence[SolveTask]) -> list[Outcome]:
        for task in tasks:
            if task not in cache:
                cache[task] = run_task(task)
        return [cache[t] for t in tasks]

    return run


def _quiet_worker() -> None:
    # A solver library may print to the C-level stdout; in a worker that would tear the
    # progress bar apart, so the worker's stdout goes to /dev/null (stderr is kept).
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    sys.stdout = open(os.devnull, "w")  # lives as long as the worker


#: The environment variables that set the BLAS thread count of a process at its start-up.
BLAS_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Within: processes started (spawned) get one BLAS thread each.

    Each worker of a pool already has a core of its own; BLAS threads on top would
    oversubscribe the cores. Spawned workers read these variables at start-up, before numpy
    loads its BLAS; the environment is restored on exit.
    """
    names = BLAS_THREAD_VARIABLES
    saved = {n: os.environ.get(n) for n in names}
    os.environ.update({n: "1" for n in names})
    try:
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v


@dataclass
class _Progress:
    """The progress bar of a pool runner (one bar, grown as tasks arrive)."""

    enabled: bool
    bar: object = None

    def add(self, n: int, label: str) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=0, file=sys.stderr, unit="solve", dynamic_ncols=True)
        self.bar.total += n
        self.bar.set_description(label)
        self.bar.refresh()

    def step(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@contextmanager
def pool_runner(
    *, jobs: int, progress: bool = True, label: Callable[[], str] | None = None
) -> Iterator[Runner]:
    """A runner on a pool of ``jobs`` worker processes, with a progress bar on stderr.

    Parameters
    ----------
    jobs : int
        Worker processes (>= 1); 1 solves in this process (no pool).
    progress : bool
        Show a tqdm bar on standard error.
    label : callable, optional
        Returns the text shown before the bar (the study being run).

    Yields
    ------
    Runner
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1; got {jobs!r}")
    bar = _Progress(enabled=progress)
    cache: dict[SolveTask, Outcome] = {}
    executor: ProcessPoolExecutor | None = None
    if jobs > 1:
        with single_threaded_blas():
            executor = ProcessPoolExecutor(
                max_workers=jobs,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_quiet_worker,
            )

    def run(tasks: Sequence[SolveTask]) -> list[Outcome]:
        todo = list(dict.fromkeys(t for t in tasks if t not in cache))
        bar.add(len(todo), label() if label is not None else "solving")
        if executor is None:
            for task in todo:
                cache[task] = run_task(task)
                bar.step()
        else:
            futures = {executor.submit(run_task, t): t for t in todo}
            for fut in as_completed(futures):
                cache[futures[fut]] = fut.result()
                bar.step()
        return [cache[t] for t in tasks]

    try:
        if executor is not None:
            with single_threaded_blas():
                # spawn the workers now, while the environment says one BLAS thread
                list(executor.map(int, range(jobs)))
        yield run
    finally:
        bar.close()
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
