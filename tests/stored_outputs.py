"""Stored outputs of every solver, recorded so that a change meant to move code and nothing
else can be shown to change no number.

What is stored (``tests/data/stored_outputs.npz``, compressed): for every bundled case
(``cases/*.toml``), every theory, the case file's posture and one other, and for
:data:`RANDOM_ARMS` seeded random arms of ``tests/arm_strategies.py``, the result of

- the exact solver by both methods (``analytic`` / ``dynamic-stiffness`` and ``paper``),
- the project's finite elements at their default mesh (``fem``),
- the exudyn model at a small mesh (``exudyn``, :data:`EXUDYN_ELEMENTS` elements a link),

namely the frequencies (Hz), the mode shapes at the common stations (21 a link, global
displacements, the result's own normalisation) and the stated accuracy
(``accuracy.frequency_error``); a request the solver refuses or cannot deliver is stored as
the exception's class name. The random arms themselves are stored too (as the ``repr`` of the
:class:`~flexmodes.model.Manipulator`), so the comparison does not depend on hypothesis
drawing the same arms again.

The comparison lives in ``tests/analytic/test_stored_outputs.py`` (exact methods) and
``tests/fem/test_stored_outputs.py`` (fem, exudyn).

Re-recording after a deliberate numerical change (run from the repository's root)::

    .venv/bin/python tests/stored_outputs.py --record                  # every solver
    .venv/bin/python tests/stored_outputs.py --record --only paper     # one of: SOLVERS

``--only`` re-records the entries of one solver and keeps the others as they were; say in the
commit which solver changed and why.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from flexmodes.cases import load_case
from flexmodes.errors import CaseError, SolverError
from flexmodes.model import (  # noqa: F401 - the names eval() needs to rebuild a stored arm
    THEORIES,
    Box,
    Circle,
    Custom,
    Joint,
    Link,
    Manipulator,
    Material,
    Rectangle,
    Tube,
)
from flexmodes.results import ModalResult
from flexmodes.solvers import solve

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "stored_outputs.npz"
CASES = ROOT / "cases"

#: Modes asked of every solver: enough to reach the axial modes of the bundled cases.
MODES = 8
#: Modes asked for the random arms (each solve stays well under a second).
RANDOM_MODES = 6
#: Seeded random arms drawn from ``arm_strategies.arms``.
RANDOM_ARMS = 20
#: Elements a link of the exudyn model: small, to keep the recording under a minute.
EXUDYN_ELEMENTS = 6
#: The four solver set-ups, by the name ``--only`` takes.
SOLVERS: dict[str, dict[str, object]] = {
    "dynamic-stiffness": {"solver": "analytic", "method": "dynamic-stiffness"},
    "paper": {"solver": "analytic", "method": "paper"},
    "fem": {"solver": "fem"},
    "exudyn": {"solver": "exudyn", "elements": EXUDYN_ELEMENTS},
}


@dataclass(frozen=True)
class Problem:
    """One stored problem: a key prefix, an arm, a theory and a mode count."""

    key: str
    arm: Manipulator
    theory: str
    modes: int


def other_posture(arm: Manipulator) -> Manipulator:
    """The arm with its shoulder turned by 35 degrees and every elbow by a different amount
    (70, 105, ... degrees)."""
    angles = [a + 35.0 * (i + 1) for i, a in enumerate(arm.angles_deg)]
    shoulder = replace(arm.joints[0], angle_deg=angles[0])
    return replace(arm, joints=(shoulder, *arm.joints[1:])).with_angles(angles[1:])


def random_arms(count: int = RANDOM_ARMS) -> list[Manipulator]:
    """``count`` arms of ``arm_strategies.arms`` (up to 4 links), drawn derandomised."""
    from arm_strategies import arms
    from hypothesis import HealthCheck, Phase, given, settings

    drawn: list[Manipulator] = []

    @settings(
        derandomize=True,
        max_examples=count,
        database=None,
        phases=[Phase.generate],
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(arms(max_links=4))
    def draw(arm: Manipulator) -> None:
        drawn.append(arm)

    draw()
    return drawn[:count]


def case_problems() -> Iterator[Problem]:
    """Every bundled case, every theory, the file's posture and :func:`other_posture`."""
    for path in sorted(CASES.glob("*.toml")):
        arm = load_case(path)
        for posture, posed in (("file", arm), ("other", other_posture(arm))):
            for theory in THEORIES:
                yield Problem(f"case/{path.stem}/{posture}/{theory}", posed, theory, MODES)


def arm_problems(arms: list[Manipulator]) -> Iterator[Problem]:
    """The random arms, theories in turn."""
    for i, arm in enumerate(arms):
        theory = THEORIES[i % len(THEORIES)]
        yield Problem(f"arm/{i:02d}/{theory}", arm, theory, RANDOM_MODES)


def run(problem: Problem, name: str) -> ModalResult | str:
    """The result of solver set-up ``name`` on ``problem``, or the class name of what it
    raised. Accuracy warnings are silenced: the stated accuracy is stored instead."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return solve(
                problem.arm,
                theory=problem.theory,  # type: ignore[arg-type]
                modes=problem.modes,
                **SOLVERS[name],  # type: ignore[arg-type]
            )
        except (CaseError, SolverError) as exc:  # stored: a refusal must stay a refusal
            return type(exc).__name__


def arrays_of(result: ModalResult | str) -> dict[str, np.ndarray]:
    """The stored arrays of one result."""
    if isinstance(result, str):
        return {"error": np.array(result)}
    out = {"frequencies_hz": result.frequencies_hz, "shapes": result.shapes}
    if result.accuracy is not None:
        out["frequency_error"] = result.accuracy.frequency_error
    return out


def load() -> dict[str, np.ndarray]:
    """The stored arrays, by key ``<solver>|<problem key>|<array>``."""
    with np.load(DATA) as data:
        return {key: data[key] for key in data.files}


def stored_arms(stored: dict[str, np.ndarray]) -> list[Manipulator]:
    """The random arms as stored."""
    return [eval(str(text)) for text in stored["arms"]]


def problems(arms: list[Manipulator]) -> list[Problem]:
    """Every stored problem, in order."""
    return [*case_problems(), *arm_problems(arms)]


def differences(
    name: str, *, rtol: float = 0.0, field_rtol: dict[str, float] | None = None
) -> list[str]:
    """Where solver set-up ``name`` now differs from the stored outputs, one line each:
    bitwise (``rtol=0``), else by more than ``rtol`` relative to each array's largest entry
    (NaN where NaN was stored); ``field_rtol`` overrides ``rtol`` for the arrays it names
    (``frequencies_hz``, ``shapes``, ``frequency_error``)."""
    stored = load()
    found: list[str] = []
    for problem in problems(stored_arms(stored)):
        prefix = f"{name}|{problem.key}|"
        was = {k[len(prefix) :]: v for k, v in stored.items() if k.startswith(prefix)}
        now = arrays_of(run(problem, name))
        if was.keys() != now.keys():
            found.append(f"{problem.key}: stored {sorted(was)}, now {sorted(now)}")
            continue
        for field, old in was.items():
            new = now[field]
            tol = (field_rtol or {}).get(field, rtol)
            if old.dtype.kind == "U" or new.dtype.kind == "U":
                same = str(old) == str(new)
            elif old.shape != new.shape:
                same = False
            elif tol == 0.0:
                same = old.tobytes() == new.tobytes()
            else:
                scale = np.nanmax(np.abs(old), initial=0.0)
                same = bool(
                    np.array_equal(np.isnan(old), np.isnan(new))
                    and np.all(np.abs(np.nan_to_num(new - old)) <= tol * scale)
                )
            if not same:
                found.append(f"{problem.key} {field}: stored {old!r}, now {new!r}")
    return found


def record(only: str | None) -> None:
    """Solve every problem and write :data:`DATA` (only solver ``only`` if given)."""
    if only is None:
        arms = random_arms()
        out: dict[str, np.ndarray] = {"arms": np.array([repr(a) for a in arms])}
    else:
        out = load()
        arms = stored_arms(out)
        out = {k: v for k, v in out.items() if not k.startswith(f"{only}|")}
    for arm in arms:  # the repr must give the arm back, or the comparison would drift
        assert eval(repr(arm)) == arm
    names = list(SOLVERS) if only is None else [only]
    for name in names:
        start = time.perf_counter()
        for problem in problems(arms):
            for field, value in arrays_of(run(problem, name)).items():
                out[f"{name}|{problem.key}|{field}"] = value
        print(f"{name}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **out)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1e6:.2f} MB)", file=sys.stderr)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help="solve and write the file")
    parser.add_argument("--only", choices=list(SOLVERS), help="re-record one solver only")
    args = parser.parse_args(argv)
    if not args.record:
        parser.error("nothing to do: pass --record")
    record(args.only)


if __name__ == "__main__":
    # run as a script, tests/ comes first on the path, where tests/analytic would shadow the
    # analytic package: put the repository first and tests/ (for arm_strategies) last
    sys.path[0] = str(ROOT)
    sys.path.append(str(ROOT / "tests"))
    main()
