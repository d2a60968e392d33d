"""Regenerate the committed reports and their screenshots, from the checkout's root:

    python -m validation.regenerate

writes ``reports/latest`` (the default suite), ``reports/three_link_industrial`` (the
single-arm report of the bundled three-link arm) and ``reports/screenshots`` (the first screen
and a mode-shape figure of each, from headless Chromium), and prints the run time of each.
The benchmarks' report (``reports/benchmarks``) is made by ``python -m benchmarks``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from validation import screenshots
from validation.bundled import case_path
from validation.command import report_command

REPORTS = Path("reports")


def main() -> int:
    """Write the reports and screenshots; the worst exit status of the steps."""
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"load average before: {load}", file=sys.stderr)
    status = 0
    timings = []
    for label, kwargs in (
        ("default suite", {"out": REPORTS / "latest"}),
        (
            "three-link arm",
            {
                "case": str(case_path("three_link_industrial")),
                "out": REPORTS / "three_link_industrial",
            },
        ),
    ):
        start = time.perf_counter()
        status = max(status, report_command(**kwargs))
        timings.append(f"{label}: {time.perf_counter() - start:.1f} s")
    status = max(
        status,
        screenshots.main(
            [
                str(REPORTS / "latest"),
                str(REPORTS / "three_link_industrial"),
                "--out",
                str(REPORTS / "screenshots"),
            ]
        ),
    )
    print("; ".join(timings), file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
