"""The ``flexmodes`` command line.

Exit status: 0 on success, 2 for bad input (a refused case file or option, an impossible
request, a request over the memory budget), 1 when a solver cannot deliver, 130 when
interrupted (Ctrl-C). Every refusal and failure is one line on standard error, never a
traceback; warnings are one line each, ``flexmodes: warning: ...``, with exit status 0.
Everything printed from the input (a case name, a file name) has its control characters
escaped (:func:`flexmodes.text.printable`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from collections.abc import Iterable, Sequence

from flexmodes.cases import read_case
from flexmodes.errors import AccuracyWarning, CaseError, PlausibilityWarning, SolverError
from flexmodes.model import THEORIES
from flexmodes.results import SOLVERS, ModalResult
from flexmodes.text import joint_angles_text, plural, printable

EXIT_OK, EXIT_SOLVER, EXIT_INPUT = 0, 1, 2
#: Exit status after Ctrl-C: 128 + SIGINT, as a shell reports a process ended by it.
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors exit with status 2 and one clear line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(
            EXIT_INPUT,
            printable(f"{self.prog}: error: {message} (see '{self.prog} --help')") + "\n",
        )


def _parse_angles(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip() != ""]
    except ValueError:
        raise CaseError(
            "<command line>",
            "--angles",
            repr(text),
            "comma-separated numbers in degrees, e.g. 45,90",
        ) from None
    if not values or not all(math.isfinite(v) for v in values):
        raise CaseError(
            "<command line>",
            "--angles",
            repr(text),
            "comma-separated finite numbers in degrees, e.g. 45,90",
        )
    return values


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="flexmodes",
        description="Natural frequencies and mode shapes of planar multi-link flexible "
        "manipulators: exact, finite elements and exudyn, cross-validated.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (
        _add_solve,
        _add_check,
        _add_report,
        _add_sweep,
        _add_cases,
        _add_export,
        _add_identify,
    ):
        add(sub)
    return parser


def _add_solve(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("solve", help="natural frequencies (and mode shapes) of one case file")
    s.set_defaults(handler=_solve)
    s.add_argument("case", help="a TOML case file (format: docs/CASE_FORMAT.md)")
    s.add_argument("--solver", choices=SOLVERS, default="analytic")
    s.add_argument("--theory", choices=THEORIES, default="timoshenko")
    s.add_argument(
        "--method",
        choices=("dynamic-stiffness", "paper"),
        default=None,
        help="exact method of the analytic solver (default dynamic-stiffness)",
    )
    s.add_argument(
        "--modes",
        type=int,
        default=10,
        metavar="N",
        help="the N lowest natural frequencies (default 10)",
    )
    s.add_argument(
        "--angles",
        default=None,
        metavar="DEG[,DEG...]",
        help="theta_2 ... theta_n in degrees, overriding the file",
    )
    s.add_argument(
        "--elements",
        type=int,
        default=None,
        metavar="N",
        help="elements per link for fem and exudyn (default: fem a fixed mesh converged to 1e-6 on "
        "the bundled cases; exudyn a mesh chosen per link from the case)",
    )
    s.add_argument(
        "--memory-budget",
        type=float,
        default=None,
        metavar="GB",
        help="refuse a request whose estimated peak memory exceeds GB gigabytes (1 GB = 1e9 "
        "bytes; inf: no limit; default: half the memory available)",
    )
    s.add_argument(
        "--time-budget",
        type=float,
        default=None,
        metavar="S",
        help="refuse a request whose estimated run time on one core exceeds S seconds (an "
        "order of magnitude; inf: no limit; default 3600)",
    )
    s.add_argument("--json", action="store_true", help="print one JSON document")
    s.add_argument(
        "--shapes", action="store_true", help="include mode shapes in the JSON (needs --json)"
    )


def _add_check(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser(
        "check",
        help="check a case file and print a summary of its model (links, joints, bodies), "
        "with a warning for each implausible value",
    )
    c.set_defaults(handler=_check)
    c.add_argument("case", help="a TOML case file (format: docs/CASE_FORMAT.md)")


def _add_report(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser(
        "report",
        help="cross-validate one arm (a case file), or run a suite of validation studies, and "
        "write the report (HTML, Markdown, data)",
        description="With a case file: a report on that arm (model summary, natural "
        "frequencies from the exact solver with fem and exudyn beside them, theories, mode "
        "shapes, convergence, joint flexibility, posture map, cross-checks). Without one: "
        "the suite of --suite (default: the bundled default suite). See docs/REPORT.md.",
    )
    r.set_defaults(handler=_report)
    r.add_argument("case", nargs="?", default=None, help="a TOML case file (docs/CASE_FORMAT.md)")
    r.add_argument(
        "--suite",
        default=None,
        metavar="NAME",
        help="a bundled suite (default, quick) or the path of a study file "
        "(docs/STUDY_FORMAT.md); default: default",
    )
    r.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="the report folder, replaced atomically (default: reports/latest for a suite, "
        "reports/<case file name> for a case)",
    )
    r.add_argument(
        "--angles",
        action="append",
        default=None,
        metavar="DEG[,DEG...]",
        help="a posture theta_2 ... theta_n in degrees (repeat for several; default: the "
        "case file's); case reports only",
    )
    r.add_argument("--modes", type=int, default=None, metavar="N", help="modes (default 10)")
    r.add_argument("--theory", choices=THEORIES, default=None, help="theory (default timoshenko)")
    r.add_argument(
        "--quick",
        action="store_true",
        help="a reduced case report (6 modes, meshes to 32 elements a link, 2 sweep points "
        "a decade, a coarser posture map)",
    )
    r.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes (default: every available core)",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bars on standard error")


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    w = sub.add_parser(
        "sweep",
        help="exact frequencies over a joint-stiffness range, a posture grid, a payload range "
        "or their product, to CSV and JSON; on a dask cluster with --workers or --scheduler",
        description="--joint I --stiffness LO:HI:N (N log-spaced k_T from LO to HI N m/rad), "
        "--angles LO:HI:N[,LO:HI:N...] (a grid of theta_2 ... theta_n in degrees), --payload "
        "LO:HI:N (the mass at the tip of the last link, kg), or several of them: their product "
        "grid, also written as PREFIX.npz. See README, 'Distributed sweeps'.",
    )
    w.set_defaults(handler=_sweep)
    w.add_argument("case", help="a TOML case file (docs/CASE_FORMAT.md)")
    w.add_argument("--joint", default=None, metavar="I[,I...]", help="joint(s) swept (1: shoulder)")
    w.add_argument("--stiffness", default=None, metavar="LO:HI:N", help="k_T range, N m/rad")
    w.add_argument("--angles", default=None, metavar="LO:HI:N[,...]", help="posture grid, deg")
    w.add_argument(
        "--posture",
        default=None,
        metavar="DEG[,DEG...]",
        help="posture of a stiffness or payload sweep",
    )
    w.add_argument("--theory", choices=THEORIES, default="timoshenko")
    w.add_argument("--modes", type=int, default=6, metavar="N", help="modes (default 6)")
    w.add_argument("--out", default=None, metavar="PREFIX", help="writes PREFIX.csv, PREFIX.json")
    w.add_argument("--figure", default=None, metavar="FILE.png", help="also draw a figure")
    _add_sweep_distribution(w)


def _add_sweep_distribution(w: argparse.ArgumentParser) -> None:
    """The payload axis of a grid, and where the grid runs (dask.distributed)."""
    w.add_argument(
        "--payload",
        default=None,
        metavar="LO:HI:N",
        help="payload range, kg: N linearly spaced masses at the tip of the last link (its "
        "rotary inertia as in the case file)",
    )
    d = w.add_argument_group(
        "distributed execution (needs the extra flexmodes[distributed])",
        "The grid is cut into chunks computed by dask workers and gathered in grid order; a "
        "failed chunk is submitted again, and one that fails every attempt leaves NaN in the "
        'files written, marked "complete": false, with exit status 1.',
    )
    d.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="run on a local dask cluster of N worker processes (one thread each)",
    )
    d.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run on the workers of the running dask scheduler at this address",
    )
    d.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        metavar="POINTS",
        help="points a chunk, rounded to whole batches of 64 postures (default: about 4 chunks "
        "a worker, at most 1024 points)",
    )
    d.add_argument(
        "--retries",
        type=int,
        default=None,
        metavar="N",
        help="attempts after the first of a failed chunk (default 2)",
    )
    d.add_argument("--no-progress", action="store_true", help="no progress bar on standard error")


def _add_cases(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser(
        "cases",
        help="list the bundled case files, or print one (to copy and edit)",
    )
    c.set_defaults(handler=_cases)
    c.add_argument("name", nargs="?", default=None, help="a bundled case to print as TOML")


def _table(result: ModalResult) -> str:
    lines = [
        f"{printable(result.case)}: solver {result.solver}, theory {result.theory}, "
        f"angles {', '.join(f'{a:g}' for a in result.angles_deg)} deg",
        f"{'mode':>4}  {'frequency (Hz)':>18}  {'kind':<8}  {'axial share':>11}"
        + ("  est. rel. error" if result.accuracy is not None else ""),
    ]
    errors = None if result.accuracy is None else result.accuracy.frequency_error
    backward = None if result.accuracy is None else result.accuracy.backward_error
    if backward is not None:
        lines[1] += "  backward error"
    fractions = result.axial_energy_fraction
    for i, f in enumerate(result.frequencies_hz):
        share = math.nan if fractions is None else float(fractions[i])
        if f == 0.0:
            kind, share_text = "rigid", "-"
        elif math.isnan(share):
            kind, share_text = "-", "-"
        else:
            kind = "axial" if share > 0.5 else "bending"
            share_text = f"{100 * share:.3g} %"
        row = f"{i + 1:>4}  {f:>18.10g}  {kind:<8}  {share_text:>11}"
        if errors is not None:
            row += f"  {_error_text(float(errors[i])):>16}"
        if backward is not None:
            row += f"  {_error_text(float(backward[i]), floor=1e-16):>14}"
        lines.append(row)
    lines.append(f"({result.elapsed_s * 1e3:.1f} ms)")
    return "\n".join(lines)


def _error_text(value: float, *, floor: float = 1e-12) -> str:
    """An error estimate for the table: round-off (below ``floor``) shown as a bound, not as
    data."""
    if math.isnan(value):
        return "-"
    if value < floor:
        return f"< {floor:.0e}"
    return f"{value:.1e}"


def _warning_lines(texts: Iterable[str]) -> None:
    """Each warning as one line on standard error, a repeated one once (numpy warns for
    every array it overflows in)."""
    seen: set[str] = set()
    for text in texts:
        if text not in seen:
            seen.add(text)
            print(printable(f"flexmodes: warning: {text}"), file=sys.stderr)


def _recorded(caught: Iterable[warnings.WarningMessage], solver: str) -> list[str]:
    """Our warnings as they are; any other (numpy's RuntimeWarnings on an overflow) one line
    per category, its distinct messages joined."""
    ours: list[str] = []
    others: dict[str, dict[str, None]] = {}  # an ordered set of messages per category
    for w in caught:
        if issubclass(w.category, AccuracyWarning | PlausibilityWarning):
            ours.append(str(w.message))
        else:
            others.setdefault(w.category.__name__, {})[str(w.message)] = None
    for category, messages in others.items():
        ours.append(f"solver {solver}: {category}: {'; '.join(messages)}")
    return ours


def _angles_option(text: str, n_links: int) -> list[float]:
    angles = _parse_angles(text)
    if len(angles) != n_links - 1:
        allowed = (
            "no --angles: a 1-link case has only theta_1, which changes no frequency"
            if n_links == 1
            else f"{joint_angles_text(n_links)} for this {n_links}-link case"
        )
        raise CaseError("<command line>", "--angles", plural(len(angles), "value"), allowed)
    return angles


def _solve(args: argparse.Namespace) -> int:
    from flexmodes.solvers import solve

    if args.shapes and not args.json:
        raise CaseError(
            "<command line>",
            "--shapes",
            "--shapes without --json",
            "--shapes only with --json (the table has no mode shapes)",
        )
    budget = None
    if args.memory_budget is not None:
        if not args.memory_budget > 0:  # NaN fails this too
            raise CaseError(
                "<command line>",
                "--memory-budget",
                repr(args.memory_budget),
                "a number of GB > 0 (inf: no limit)",
            )
        budget = args.memory_budget * 1e9
    if args.time_budget is not None and not args.time_budget > 0:  # NaN fails this too
        raise CaseError(
            "<command line>", "--time-budget", repr(args.time_budget), "a number of seconds > 0"
        )
    case = read_case(args.case)
    _warning_lines(str(w) for w in case.warnings)
    manipulator = case.manipulator
    if args.angles is not None:
        manipulator = manipulator.with_angles(_angles_option(args.angles, manipulator.n_links))
    if args.theory == "timoshenko":
        for i, link in enumerate(manipulator.links):
            if not link.has_shear_coefficient:
                raise CaseError(
                    args.case,
                    f"links[{i}].section.shear_coefficient",
                    "a custom section without a shear coefficient",
                    "a number in (0, 1] in the section or the link, for the timoshenko theory",
                )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        try:
            result = solve(
                manipulator,
                solver=args.solver,
                theory=args.theory,
                modes=args.modes,
                elements=args.elements,
                method=args.method,
                memory_budget=budget,
                time_budget=args.time_budget,
            )
        except (SolverError, CaseError):
            raise
        except Exception as exc:  # a bug: still no traceback for users
            raise SolverError(args.solver, f"unexpected {type(exc).__name__}: {exc}") from exc
        finally:
            # what the solver said before it failed helps to read its failure
            _warning_lines(_recorded(caught, args.solver))
    if args.json:
        print(json.dumps(result.to_dict(include_shapes=args.shapes), allow_nan=False))
    else:
        print(_table(result))
    return EXIT_OK


def _check(args: argparse.Namespace) -> int:
    from flexmodes.summary import format_summary, summarise

    case = read_case(args.case)
    print(format_summary(summarise(case.manipulator)))
    _warning_lines(str(w) for w in case.warnings)
    if case.warnings:
        print(
            f"{plural(len(case.warnings), 'warning')}: the case is valid and is solved as "
            "given; see the lines on standard error",
        )
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    # the harness is imported only here: the command line is the one layer above it
    from validation.command import report_command

    return report_command(
        suite=args.suite,
        case=args.case,
        out=args.out,
        jobs=args.jobs,
        progress=not args.no_progress,
        angles=args.angles,
        modes=args.modes,
        theory=args.theory,
        quick=args.quick,
    )


def _sweep(args: argparse.Namespace) -> int:
    from validation.sweep_command import Execution, sweep_command

    return sweep_command(
        case=args.case,
        joint=args.joint,
        stiffness=args.stiffness,
        angles=args.angles,
        posture=args.posture,
        payload=args.payload,
        theory=args.theory,
        modes=args.modes,
        out=args.out,
        figure=args.figure,
        execution=Execution(
            scheduler=args.scheduler,
            workers=args.workers,
            chunk_size=args.chunk_size,
            retries=args.retries,
            progress=not args.no_progress,
        ),
    )


def _cases(args: argparse.Namespace) -> int:
    from validation.bundled import bundled_cases, case_path

    if args.name is not None:
        try:
            path = case_path(args.name)
        except KeyError as exc:
            raise CaseError(
                "<command line>", "cases NAME", repr(args.name), str(exc.args[0])
            ) from None
        sys.stdout.write(path.read_text(encoding="utf-8"))
        return EXIT_OK
    cases = bundled_cases()
    width = max(len(c.name) for c in cases)
    for c in cases:
        print(f"{c.name:<{width}}  {c.links} link{'s' if c.links != 1 else ' '}  {c.title}")
    print(f"(in {cases[0].path.parent}; print one with: flexmodes cases NAME > my_arm.toml)")
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# export and identify (docs/MODAL_MODELS.md); their logic lives in flexmodes.commands
# --------------------------------------------------------------------------------------------


def _add_export(sub: argparse._SubParsersAction) -> None:
    from flexmodes.commands import add_export_arguments, export_command

    e = sub.add_parser(
        "export",
        help="write modes, frequency responses or a state-space model to CSV, .npz, .mat, "
        "UFF or JSON",
    )
    e.set_defaults(handler=export_command)
    add_export_arguments(e)


def _add_identify(sub: argparse._SubParsersAction) -> None:
    from flexmodes.commands import add_identify_arguments, identify_command

    i = sub.add_parser(
        "identify",
        help="fit case parameters (joint stiffness, payload, ...) to measured frequencies",
    )
    i.set_defaults(handler=identify_command)
    add_identify_arguments(i)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    A refusal (:class:`~flexmodes.errors.CaseError`) is exit status 2, a solver failure
    (:class:`~flexmodes.errors.SolverError`) 1, Ctrl-C 130; each one line on standard error.
    """
    try:
        args = _build_parser().parse_args(argv)
        return args.handler(args)
    except CaseError as exc:
        print(printable(f"flexmodes: error: {exc.command_line_text()}"), file=sys.stderr)
        return EXIT_INPUT
    except SolverError as exc:
        print(printable(f"flexmodes: {exc}"), file=sys.stderr)
        return EXIT_SOLVER
    except KeyboardInterrupt:
        print("flexmodes: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`flexmodes solve ... | head`): not an error of ours
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
