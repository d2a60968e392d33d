"""``flexmodes report``: run a suite of studies, or cross-validate one arm, and write the report.

The command line (:mod:`flexmodes.cli`) parses the options and calls :func:`report_command`;
everything else happens here. The order of work makes a bad request cheap: the study file
(or the arm's suite) is read and validated, and the report folder is checked, locked and
cleaned of earlier killed runs, before anything is computed.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from flexmodes.cases import read_case
from flexmodes.errors import CaseError
from flexmodes.model import THEORIES, Manipulator, Theory
from flexmodes.text import printable
from validation.folder import report_folder
from validation.report import Report, build_report, file_count, write_into
from validation.runner import Progress, pool_runner
from validation.suite import Suite, load_suite, parse_suite, run_suite

DEFAULT_SUITE = "default"
DEFAULT_OUT = "reports/latest"


def default_jobs() -> int:
    """Worker processes: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class ArmProfile:
    """How much a single-arm report computes.

    Attributes
    ----------
    name : str
    modes : int
        Default number of modes.
    elements : tuple of int
        The convergence study's meshes (elements per link).
    points_per_decade, refine_iterations : int
        Of each joint's stiffness sweep.
    map_points : int
        Angles per axis of the posture map.
    """

    name: str
    modes: int
    elements: tuple[int, ...]
    points_per_decade: int
    refine_iterations: int
    map_points: int


#: The full report, and the reduced one of ``--quick`` (fewer modes, meshes, sweep points and
#: map postures; every section is still there).
PROFILES = {
    "full": ArmProfile("full", 10, (2, 4, 8, 16, 32, 64, 128, 256), 4, 4, 37),
    "quick": ArmProfile("quick", 6, (2, 4, 8, 16, 32), 2, 2, 13),
}


def arm_document(
    case: str,
    *,
    arm: Manipulator,
    postures: Sequence[Sequence[float]] | None,
    modes: int | None,
    theory: Theory,
    profile: ArmProfile,
) -> dict[str, Any]:
    """The study document of a single-arm report (what a study file would say).

    Parameters
    ----------
    case : str
        The case file's path.
    arm : Manipulator
        The case, loaded (for its number of links and its posture).
    postures : sequence of postures, optional
        theta_2 ... theta_n of each, degrees; default the case file's posture.
    modes : int, optional
        Default: the profile's.
    theory : str
    profile : ArmProfile
    """
    postures = [list(p) for p in postures] if postures else [list(arm.angles_deg[1:])]
    modes = modes or profile.modes
    doc: dict[str, Any] = {
        "name": arm.name,
        "description": f"Cross-validation of the arm of {Path(case).name} ({profile.name} "
        "profile): the exact solver, the project's finite elements and exudyn.",
        "modes": modes,
        "model": {"case": case},
        "arm": {"case": case, "postures": postures, "theory": theory},
        "shapes": {"case": case, "postures": postures, "theory": theory},
        "frequency_response": {"case": case, "posture": postures[0], "theory": theory},
        "joint_flexibility": {
            "case": case,
            "posture": postures[0],
            "theory": theory,
            "points_per_decade": profile.points_per_decade,
            "refine_iterations": profile.refine_iterations,
        },
        "convergence": {
            "case": case,
            "variants": [{"posture": p} for p in postures[:1]],
            "solvers": ["fem"] if theory == "inextensible" else ["fem", "exudyn"],
            "theories": [theory],
            "elements": list(profile.elements),
            "targets": [1e-6, 1e-9],
        },
    }
    if arm.n_links in (2, 3):
        n = profile.map_points if arm.n_links == 3 else 2 * profile.map_points - 1
        doc["posture_map"] = {"case": case, "theory": theory, "theta_2": [-180, 180, n]}
        if arm.n_links == 3:
            doc["posture_map"]["theta_3"] = [-180, 180, n]
    return doc


def parse_posture(text: str, arm: Manipulator, option: str = "--angles") -> list[float]:
    """A posture of the command line: theta_2 ... theta_n of ``arm``, comma-separated degrees.

    Raises
    ------
    flexmodes.errors.CaseError
        Naming ``option``, what was found and what is allowed.
    """
    want = arm.n_links - 1
    try:
        values = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        values = []
    if len(values) != want or not all(v == v and abs(v) != float("inf") for v in values):
        angles = "theta_2" if want == 1 else f"theta_2 ... theta_{want + 1}"
        raise CaseError(
            "<command line>",
            option,
            repr(text),
            f"{want} finite angle{'s' if want != 1 else ''} in degrees ({angles}), "
            "comma-separated, e.g. " + ",".join(["45"] * want),
        )
    return values


def arm_suite(
    case: str | Path,
    *,
    angles: Sequence[str] | None = None,
    modes: int | None = None,
    theory: Theory = "timoshenko",
    quick: bool = False,
) -> Suite:
    """The suite of a single-arm report on the case file ``case``.

    Raises
    ------
    flexmodes.errors.CaseError
        For a refused case file or option.
    """
    path = Path(case)
    arm = read_case(path).manipulator  # its warnings come with the suite (the reader's)
    if theory not in THEORIES:
        raise CaseError("<command line>", "--theory", repr(theory), "one of " + ", ".join(THEORIES))
    if modes is not None and (isinstance(modes, bool) or modes < 1):
        raise CaseError("<command line>", "--modes", repr(modes), "an integer >= 1")
    if arm.n_links == 1 and angles:
        raise CaseError("<command line>", "--angles", repr(angles[0]), "nothing: one link")
    postures = [parse_posture(a, arm) for a in angles or ()]
    doc = arm_document(
        str(path.resolve()),
        arm=arm,
        postures=postures,
        modes=modes,
        theory=theory,
        profile=PROFILES["quick" if quick else "full"],
    )
    return parse_suite(doc, source=str(path), folder=path.resolve().parent)


def report_command(
    *,
    suite: str | None = None,
    case: str | None = None,
    out: str | Path | None = None,
    jobs: int | None = None,
    progress: bool = True,
    angles: Sequence[str] | None = None,
    modes: int | None = None,
    theory: Theory | None = None,
    quick: bool = False,
    stream: TextIO | None = None,
) -> int:
    """Run a suite (or a single-arm report on ``case``) and write its report into ``out``.

    Parameters
    ----------
    suite : str, optional
        A bundled suite name or the path of a study file (default ``default``).
    case : str, optional
        A case file: a single-arm report instead of a suite.
    out : path, optional
        The report folder (replaced atomically if it holds an earlier report); default
        ``reports/latest`` for a suite, ``reports/<case file stem>`` for a case.
    jobs : int, optional
        Worker processes; default: every core available.
    progress : bool
        Progress bars on standard error.
    angles, modes, theory, quick
        Of a single-arm report (see ``flexmodes report --help``).
    stream : text file, optional
        Where the closing lines go (default standard error).

    Returns
    -------
    int
        0 if every cross-check passes, 1 if any fails or the report could not be written
        (the previous report is then intact).

    Raises
    ------
    flexmodes.errors.CaseError
        For a bad study or case file, option or ``out``; nothing is run then.
    """
    stream = stream or sys.stderr
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise CaseError("<command line>", "--jobs", repr(jobs), "an integer >= 1")
    spec, out = _report_spec(
        suite=suite, case=case, out=out, angles=angles, modes=modes, theory=theory, quick=quick
    )
    for warning in spec.warnings:
        print(printable(f"flexmodes: warning: {warning}"), file=stream)
    jobs = jobs or default_jobs()
    start = time.perf_counter()
    with report_folder(out) as target:
        bars = Progress(enabled=progress, stream=stream)
        with pool_runner(jobs=jobs, progress=bars) as run:
            data = run_suite(spec, run=run, progress=bars)
        report = build_report(data, jobs=jobs, progress=bars)
        try:
            with bars.stage("writing", file_count(report), unit="file"):
                folder = target.publish(lambda f: write_into(report, f, bars))
        except OSError as exc:
            print(
                f"flexmodes: error: cannot write the report into {target.out}: "
                f"{exc.strerror or exc} (the previous report there is unchanged)",
                file=stream,
            )
            return 1
    _print_outcome(report, spec.name, time.perf_counter() - start, folder, stream)
    return 0 if report.passed else 1


def _report_spec(
    *,
    suite: str | None,
    case: str | None,
    out: str | Path | None,
    angles: Sequence[str] | None,
    modes: int | None,
    theory: Theory | None,
    quick: bool,
) -> tuple[Suite, str | Path]:
    """The suite a report runs (a study file, or a single-arm report on ``case``) and its
    folder; the options of a single-arm report are refused without a case file."""
    if case is not None and suite is not None:
        raise CaseError("<command line>", "--suite", repr(suite), "nothing with a case file")
    if case is not None:
        spec = arm_suite(
            case, angles=angles, modes=modes, theory=theory or "timoshenko", quick=quick
        )
        return spec, out or Path("reports") / Path(case).stem
    for name, value in (("--angles", angles), ("--modes", modes), ("--theory", theory)):
        if value:
            raise CaseError("<command line>", name, repr(value), "only with a case file")
    if quick:
        raise CaseError("<command line>", "--quick", "given", "only with a case file")
    return load_suite(suite or DEFAULT_SUITE), out or DEFAULT_OUT


def _print_outcome(report: Report, name: str, seconds: float, folder: Path, stream: TextIO) -> None:
    """The closing lines of a report: each failed cross-check, the count, where to look."""
    passed = sum(c.passed for c in report.checks)
    for c in report.checks:
        if not c.passed:
            print(
                printable(f"flexmodes: FAIL {c.study}: {c.name} (worst {c.worst_case})"),
                file=stream,
            )
    print(
        printable(
            f"flexmodes: report {name!r} written in {seconds:.1f} s: "
            f"{passed} of {len(report.checks)} cross-checks pass"
        ),
        file=stream,
    )
    print(f"flexmodes: open {folder / 'index.html'}", file=stream)
