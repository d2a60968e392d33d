"""``python -m benchmarks``: run the benchmark suite and write its report.

Exit status: 0 on success, 2 for bad options, 1 when a benchmark fails (its error on stderr).
Not part of CI: the report (reports/benchmarks/ by default) is committed by hand.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import traceback
from collections.abc import Sequence
from pathlib import Path

from benchmarks.workloads import ROOT

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


def _parser() -> argparse.ArgumentParser:
    from benchmarks.suite import SECTIONS

    p = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description="Work-precision, scaling, posture maps and a profile of the three solvers, "
        "on this machine; writes Markdown, JSON and figures.",
    )
    p.add_argument(
        "--quick", action="store_true", help="a smoke run with few points (under a minute)"
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="the report folder, replaced (default: reports/benchmarks; with --quick, "
        "flexmodes-benchmarks-quick in the temporary folder, so a smoke run never lands in "
        "the committed report)",
    )
    p.add_argument(
        "--sections",
        default=",".join(SECTIONS),
        metavar="NAME[,NAME...]",
        help=f"which sections to run, of {', '.join(SECTIONS)} (default: all; profile needs "
        "work_precision or scaling)",
    )
    p.add_argument(
        "--wait-quiet",
        type=float,
        default=0.0,
        metavar="S",
        help="before each section, wait up to S seconds for other processes to leave the cores "
        "(default 0: start at once); the report records their load during each section",
    )
    p.add_argument(
        "--before",
        default=None,
        metavar="DIR",
        help="a source tree of an older commit (git archive REV | tar -x -C DIR) whose "
        "start-up, fem and exudyn are measured beside this one's, interleaved (sections "
        "startup and before_after)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes of the parallel posture map (default: every core, at least 2)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the suite; returns the exit status."""
    from benchmarks import report
    from benchmarks.suite import FULL, QUICK

    args = _parser().parse_args(argv)
    config = QUICK if args.quick else FULL
    sections = tuple(s.strip() for s in args.sections.split(",") if s.strip())
    try:
        config = dataclasses.replace(config, sections=sections)
    except ValueError as exc:
        print(f"python -m benchmarks: error: --sections: {exc}", file=sys.stderr)
        return EXIT_INPUT
    jobs = args.jobs if args.jobs is not None else max(2, os.cpu_count() or 2)
    if jobs < 2:
        print(f"python -m benchmarks: error: --jobs must be >= 2; got {jobs}", file=sys.stderr)
        return EXIT_INPUT
    config = dataclasses.replace(config, sweeps=dataclasses.replace(config.sweeps, jobs=jobs))
    if args.before:
        config = dataclasses.replace(
            config,
            startup=dataclasses.replace(config.startup, before=args.before),
            before_after=dataclasses.replace(config.before_after, before=args.before),
        )
    if args.out:
        out = Path(args.out)
    elif args.quick:
        out = Path(tempfile.gettempdir()) / "flexmodes-benchmarks-quick"
    else:
        out = ROOT / "reports" / "benchmarks"
    from benchmarks.suite import run

    try:
        results = run(config, wait_quiet_s=max(0.0, args.wait_quiet))
    except Exception as exc:  # a developer's tool: the traceback says which benchmark broke
        traceback.print_exc()
        print(f"python -m benchmarks: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    where = report.write(results, out)
    print(report.summary_text(results))
    print(f"\nsuite took {results['meta']['elapsed_s']:.0f} s; report in {where}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
