"""Start-up of the command line: what a call imports, and what ``elapsed_s`` measures.

Each check runs in a fresh interpreter (a subprocess), since what a first call imports and
times is a property of a new process. Nothing here is timed against a threshold: module sets
are compared, and the clock is checked by the order of events on one monotonic clock.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"

#: Packages no ``flexmodes solve`` needs: the harness and its reports, plotting, templating,
#: the optional extras, file formats of other commands, the benchmarks.
NEVER = (
    "matplotlib",
    "validation",
    "benchmarks",
    "jinja2",
    "tqdm",
    "dask",
    "distributed",
    "control",
    "pyuff",
    "tomlkit",
    "exudyn",
)

_PROBE = textwrap.dedent(
    """
    import contextlib, io, json, sys
    argv = json.loads(sys.argv[1])
    if argv is None:
        import flexmodes.cli
    else:
        from flexmodes.cli import main
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                status = main(argv)
            except SystemExit as exc:  # --help
                status = exc.code
        assert status == 0, status
    print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
    """
)


def loaded_packages(argv: list[str] | None) -> set[str]:
    """Top-level packages in ``sys.modules`` after ``flexmodes <argv>`` in a fresh process
    (``None``: after a bare ``import flexmodes.cli``)."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(argv)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        check=True,
    )
    return set(json.loads(out.stdout))


@pytest.mark.parametrize(
    ("argv", "also_absent"),
    [
        pytest.param(None, ("numba", "scipy", "analytic", "fem"), id="import"),
        pytest.param(["solve", "--help"], ("scipy", "analytic", "fem"), id="solve-help"),
        pytest.param(
            ["check", str(CASES / "two_link_paper.toml")], ("scipy", "analytic", "fem"), id="check"
        ),
        # the exact solver's pivots near a member's pole (which the root search meets on
        # every bundled arm) take LAPACK dsytrf from numpy's own OpenBLAS (analytic.linalg):
        # no scipy; it never needs fem
        pytest.param(
            ["solve", str(CASES / "two_link_paper.toml")], ("scipy", "fem"), id="analytic"
        ),
        pytest.param(
            ["solve", str(CASES / "three_link_industrial.toml"), "--json", "--shapes"],
            ("scipy", "fem"),
            id="analytic-json",
        ),
        # the paper method's banded LU is scipy's (imported on first use)
        pytest.param(
            ["solve", str(CASES / "two_link_paper.toml"), "--method", "paper"],
            ("fem",),
            id="analytic-paper",
        ),
        pytest.param(
            ["solve", str(CASES / "two_link_paper.toml"), "--solver", "fem"],
            ("analytic",),
            id="fem",
        ),
    ],
)
def test_a_call_imports_only_what_it_needs(argv, also_absent) -> None:
    loaded = loaded_packages(argv)
    assert loaded.isdisjoint(NEVER + also_absent), sorted(loaded & set(NEVER + also_absent))


_CLOCK = textwrap.dedent(
    """
    import json, sys, time
    solver, method, case_file = sys.argv[1:4]
    from flexmodes.cases import read_case
    from flexmodes.solvers import solve

    manipulator = read_case(case_file).manipulator
    seen = []

    class Recorder:
        # every module imported from here on passes by find_spec when its import starts
        def find_spec(self, name, path=None, target=None):
            seen.append((name, time.perf_counter()))
            return None

    sys.meta_path.insert(0, Recorder())
    result = solve(manipulator, solver=solver, modes=10, method=method or None)
    end = time.perf_counter()
    print(json.dumps({"elapsed": result.elapsed_s, "end": end, "imports": seen}))
    """
)


@pytest.mark.parametrize(
    ("solver", "method", "case", "deferred"),
    [
        # pivots near a member's pole (the root search meets them on both arms) factored by
        # numpy's own LAPACK: nothing imported inside the solve
        ("analytic", "", "two_link_paper", False),
        ("analytic", "", "cantilever_slender", False),
        # the paper method imports scipy.linalg inside the solve (its banded LU)
        ("analytic", "paper", "two_link_paper", True),
        ("fem", "", "three_link_industrial", False),
    ],
)
def test_first_solve_in_a_process_times_the_solve_without_imports(
    solver, method, case, deferred
) -> None:
    """``elapsed_s`` of the first solve in a process leaves out the imports it makes.

    Each import starts with a ``find_spec`` call, recorded on the clock the solvers use.
    The imports a solve needs always are made before its clock starts, so the clock starts
    after the last of them began: elapsed <= end - (last such start). A module deferred to
    first use (scipy.linalg in the paper method; it comes last, and everything found after
    its first module belongs to its import) is imported inside the clock and its import
    time subtracted, at least the span of its find_spec calls: elapsed <= end - (last
    start before it) - (its span). Before this was so, the first solve's elapsed_s included
    importing the solver's modules (0.1 to 1 s; 1069 ms was printed for a 79 ms solve).
    """
    out = subprocess.run(
        [sys.executable, "-c", _CLOCK, solver, method, str(CASES / f"{case}.toml")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        check=True,
    )
    t = json.loads(out.stdout)
    names = [name for name, _ in t["imports"]]
    starts = [at for _, at in t["imports"]]
    assert starts, "a first solve imports its solver"
    # fem imports scipy with its package, before its clock; the exact solver on first use
    scipy_at = next((i for i, name in enumerate(names) if name.startswith("scipy")), None)
    if solver == "analytic":
        assert (scipy_at is not None) == deferred, names
    else:
        scipy_at = None
    cut = len(starts) if scipy_at is None else scipy_at
    span = 0.0 if scipy_at is None else starts[-1] - starts[scipy_at]
    assert 0.0 < t["elapsed"] <= t["end"] - starts[cut - 1] - span
