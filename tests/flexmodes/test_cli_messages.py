"""Every refusal, failure and warning of ``flexmodes solve`` and ``flexmodes check``: one
line on standard error, worded for people, with one exit status per class of failure
(docs/CASE_FORMAT.md, "Exit status and messages"): 2 for bad input, an impossible request or
a request over the memory budget; 1 for a solver that cannot deliver; 130 for Ctrl-C.

Run in-process through :func:`flexmodes.cli.main` (the real process is tested in
tests/flexmodes/test_cli.py and for Ctrl-C below)."""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import analytic
import fem
from flexmodes.cli import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_SOLVER, main
from flexmodes.errors import OptionError

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"
ONE = CASES / "cantilever_slender.toml"
TWO = CASES / "two_link_paper.toml"
THREE = CASES / "three_link_industrial.toml"


def run(capsys: pytest.CaptureFixture, *args: str) -> tuple[int, str, list[str]]:
    """Exit status, standard output and the lines of standard error of one command."""
    status = main([str(a) for a in args])
    out = capsys.readouterr()
    return status, out.out, out.err.splitlines()


def refused(capsys: pytest.CaptureFixture, *args: str, status: int = EXIT_INPUT) -> str:
    """The one line of a refusal (or failure) with the expected status."""
    code, out, err = run(capsys, *args)
    assert code == status, err
    assert out == ""
    assert len(err) == 1, err
    return err[0]


# (arguments, the whole line on standard error)
REFUSALS = [
    (
        ["solve", THREE, "--angles", "45"],
        "<command line>: --angles: found 1 value; allowed: 2 values (theta_2, theta_3) for "
        "this 3-link case",
    ),
    (
        ["solve", TWO, "--angles", "45,90"],
        "<command line>: --angles: found 2 values; allowed: 1 value (theta_2) for this 2-link case",
    ),
    (
        ["solve", ONE, "--angles", "45"],
        "<command line>: --angles: found 1 value; allowed: no --angles: a 1-link case has only "
        "theta_1, which changes no frequency",
    ),
    (
        ["solve", TWO, "--angles", "north"],
        "<command line>: --angles: found 'north'; allowed: comma-separated numbers in degrees, "
        "e.g. 45,90",
    ),
    (
        ["solve", TWO, "--angles", "1e400"],
        "<command line>: --angles: found '1e400'; allowed: comma-separated finite numbers in "
        "degrees, e.g. 45,90",
    ),
    (
        ["solve", THREE, "--modes", "0"],
        "<command line>: --modes: found 0; allowed: an integer >= 1",
    ),
    (
        ["solve", THREE, "--elements", "8"],
        "<command line>: --elements: found 8; allowed: only with the fem or exudyn solver",
    ),
    (
        ["solve", THREE, "--solver", "fem", "--elements", "0"],
        "<command line>: --elements: found 0; allowed: an integer >= 1 (elements per link)",
    ),
    (
        ["solve", THREE, "--solver", "fem", "--method", "paper"],
        "<command line>: --method: found 'paper'; allowed: only with the analytic solver",
    ),
    (
        ["solve", THREE, "--shapes"],
        "<command line>: --shapes: found --shapes without --json; allowed: --shapes only with "
        "--json (the table has no mode shapes)",
    ),
    (
        ["solve", THREE, "--memory-budget", "0"],
        "<command line>: --memory-budget: found 0.0; allowed: a number of GB > 0 (inf: no limit)",
    ),
    (
        ["solve", THREE, "--memory-budget", "nan"],
        "<command line>: --memory-budget: found nan; allowed: a number of GB > 0 (inf: no limit)",
    ),
]


@pytest.mark.parametrize(
    ("args", "line"), REFUSALS, ids=[" ".join(map(str, r[0][2:])) for r in REFUSALS]
)
def test_each_refusal_is_one_line_with_status_2(capsys, args, line) -> None:
    assert refused(capsys, *args) == f"flexmodes: error: {line}"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["solve", THREE, "--theory", "rayleigh"], "argument --theory: invalid choice: 'rayleigh'"),
        (["solve", THREE, "--modes", "many"], "argument --modes: invalid int value: 'many'"),
        (["solve", THREE, "--frobnicate"], "unrecognized arguments: --frobnicate"),
        (["solve"], "the following arguments are required: case"),
        ([], "the following arguments are required: command"),
    ],
)
def test_a_usage_error_is_one_line_with_status_2(capsys, args, needle) -> None:
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
    assert info.value.code == EXIT_INPUT
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert err[0].endswith("--help')")


def test_memory_over_the_budget_is_refused_naming_the_option(capsys, monkeypatch) -> None:
    # a made-up estimator: 120 bytes a mode (the real ones are their packages')
    monkeypatch.setattr(
        analytic, "memory_estimate", lambda arm, *, theory, modes, **kw: 120 * modes, raising=False
    )
    line = refused(capsys, "solve", THREE, "--modes", "1000000000", "--memory-budget", "12")
    assert line.startswith("flexmodes: error: --modes 1000000000 needs about ")
    assert line.endswith(" of memory; the budget is 12 GB (--memory-budget)")


def test_a_model_the_solver_cannot_factor_is_status_1_and_names_the_solver(capsys, monkeypatch):
    def no_diagonal(*args, **kwargs):
        raise ValueError("dynamic stiffness has no diagonal at DOFs [3]")

    monkeypatch.setattr(analytic, "solve", no_diagonal)
    line = refused(capsys, "solve", THREE, status=EXIT_SOLVER)
    assert line == (
        "flexmodes: solver analytic: cannot solve this model: dynamic stiffness has no "
        "diagonal at DOFs [3]"
    )


def test_a_linear_algebra_breakdown_is_status_1(capsys, monkeypatch) -> None:
    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(fem, "solve", singular)
    line = refused(capsys, "solve", THREE, "--solver", "fem", status=EXIT_SOLVER)
    assert line == "flexmodes: solver fem: numerical breakdown on this model: Singular matrix"


def test_a_bug_in_a_solver_is_status_1_without_a_traceback(capsys, monkeypatch) -> None:
    def bug(*args, **kwargs):
        raise TypeError("'NoneType' object is not subscriptable")

    monkeypatch.setattr(analytic, "solve", bug)
    line = refused(capsys, "solve", THREE, status=EXIT_SOLVER)
    assert line == (
        "flexmodes: solver analytic: unexpected TypeError: 'NoneType' object is not subscriptable"
    )


def test_an_impossible_request_raised_by_a_solver_is_status_2(capsys, monkeypatch) -> None:
    """A solver raises OptionError for a request it cannot honour for this model (the
    contract of flexmodes.errors.OptionError); the command line names the flag."""

    def too_many(*args, **kwargs):
        raise OptionError("modes", "100", "at most 21, the degrees of freedom at --elements 1")

    monkeypatch.setattr(fem, "solve", too_many)
    line = refused(capsys, "solve", THREE, "--solver", "fem", "--modes", "100")
    assert line == (
        "flexmodes: error: <command line>: --modes: found 100; allowed: at most 21, the degrees "
        "of freedom at --elements 1"
    )


@pytest.mark.parametrize(
    "solver",
    [
        pytest.param(
            "fem",
            marks=pytest.mark.xfail(
                strict=True,
                reason="fem (ValueError) does not raise flexmodes.errors.OptionError for more "
                "modes than its mesh has degrees of freedom yet; it exits 1 until it does",
            ),
        ),
        "exudyn",
    ],
)
def test_more_modes_than_the_mesh_has_is_status_2_with_both_discretisations(capsys, solver):
    line = refused(capsys, "solve", THREE, "--solver", solver, "--elements", "1", "--modes", "100")
    assert line.startswith("flexmodes: error: <command line>: --modes: found 100")


def test_extreme_moduli_warn_in_two_lines_and_fail_in_one(capsys, tmp_path) -> None:
    """E = 1e300 Pa: the plausibility warning, numpy's RuntimeWarnings gathered in one line,
    then the solver's failure (status 1), not '<command line>: options: ...' (status 2)."""
    case = tmp_path / "huge_e.toml"
    case.write_text(THREE.read_text().replace("youngs_modulus = 70.0e9", "youngs_modulus = 1e300"))
    code, out, err = run(capsys, "solve", case, "--modes", "3")
    assert code == EXIT_SOLVER and out == ""
    assert len(err) == 3, err
    assert err[0].startswith(f"flexmodes: warning: {case}: material.youngs_modulus: found 1e300")
    assert err[1].startswith("flexmodes: warning: solver analytic: RuntimeWarning: overflow")
    assert err[2].startswith("flexmodes: solver analytic: ")


# -------------------------------------------------------------------------------------------
# case files that are not plain small UTF-8 TOML (the bounded reader, flexmodes.tomlfile)


def _special_file(tmp_path: Path, kind: str) -> Path:
    """A case path of the kind the fuzz found escaping: each gave a hang, a traceback or a
    message that did not name what was wrong."""
    p = tmp_path / f"{kind}.toml"
    text = TWO.read_text()
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dev-zero":
        p.symlink_to("/dev/zero")
    elif kind == "dev-urandom":
        p.symlink_to("/dev/urandom")
    elif kind == "bom":
        p.write_bytes(b"\xef\xbb\xbf" + text.encode())
    elif kind == "latin-1":
        p.write_bytes(text.replace("(paper)", "(papier \u00e9)").encode("latin-1"))
    elif kind == "deep-array":
        p.write_text(text + "x = " + "[" * 5000 + "]" * 5000 + "\n")
    elif kind == "deep-table":
        p.write_text(text + "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n")
    elif kind == "deep-dotted":
        p.write_text("x" + ".a" * 1000 + " = 1\n" + text)
    elif kind == "long-integer":
        p.write_text(text.replace("length = 0.5\n", "length = " + "9" * 5000 + "\n", 1))
    elif kind == "huge":
        p.write_bytes(text.encode() + b"#" * (4 * 1024 * 1024))
    elif kind == "angle-string":
        p.write_text(text.replace("angle_deg = 45.0", 'angle_deg = "45"'))
    return p


FILE_REFUSALS = [
    ("fifo", "found a special file (not a regular file); allowed: a regular TOML case file"),
    ("dev-zero", "found a special file (not a regular file); allowed: a regular TOML case file"),
    ("dev-urandom", "found a special file (not a regular file)"),
    ("bom", "found a byte-order mark (U+FEFF, bytes EF BB BF in UTF-8) at the start"),
    # the name is on line 7 of the paper's two-link case
    ("latin-1", "found a byte that is not UTF-8 (0xE9 at line 7)"),
    ("deep-array", "found arrays or tables nested too deeply to parse"),
    ("deep-table", "found arrays or tables nested too deeply to parse"),
    ("deep-dotted", "found arrays or tables nested more than 16 levels deep"),
    ("long-integer", "found an integer of more than 4300 digits"),
    ("huge", "allowed: a case file of at most 4194304 bytes"),
    ("angle-string", "joints[1].angle_deg: found '45' (a string); allowed: a number"),
]


@pytest.mark.parametrize(("kind", "text"), FILE_REFUSALS, ids=[f[0] for f in FILE_REFUSALS])
def test_a_case_file_the_reader_refuses_is_one_line_with_status_2(capsys, tmp_path, kind, text):
    path = _special_file(tmp_path, kind)
    for command in ("solve", "check"):
        line = refused(capsys, command, path)
        assert line.startswith(f"flexmodes: error: {path}: "), line
        assert text in line, line


# -------------------------------------------------------------------------------------------
# plausibility warnings and flexmodes check


def _in_gpa(tmp_path: Path) -> Path:
    case = tmp_path / "gpa.toml"
    case.write_text(TWO.read_text().replace("youngs_modulus = 210.0e9", "youngs_modulus = 210.0"))
    return case


GPA_WARNING = (
    "flexmodes: warning: {case}: material.youngs_modulus: found 210 Pa; plausible: 1e6 to "
    "1e12 Pa (structural materials, from elastomers to diamond); 210 looks like GPa "
    "(210 GPa = 2.1e11 Pa)"
)


def test_solve_prints_each_plausibility_warning_as_one_line_and_solves(capsys, tmp_path):
    """E = 210 (GPa meant) gave 6.75e-6 Hz silently; it still does, but says why."""
    case = _in_gpa(tmp_path)
    code, out, err = run(capsys, "solve", case, "--modes", "1", "--json")
    assert code == EXIT_OK
    assert err == [GPA_WARNING.format(case=case)]
    f1 = json.loads(out)["frequencies_hz"][0]
    # frequencies scale with sqrt(E): the same arm at 210 GPa, divided by sqrt(1e9)
    code, out, _ = run(capsys, "solve", TWO, "--modes", "1", "--json")
    assert f1 == pytest.approx(json.loads(out)["frequencies_hz"][0] / np.sqrt(1e9), rel=1e-9)


def test_check_prints_the_summary_and_the_warnings(capsys, tmp_path) -> None:
    case = _in_gpa(tmp_path)
    code, out, err = run(capsys, "check", case)
    assert code == EXIT_OK
    assert err == [GPA_WARNING.format(case=case)]
    lines = out.splitlines()
    assert lines[0].startswith("two-link arm (paper): 2 links, total length 1.04 m")
    assert lines[-1] == (
        "1 warning: the case is valid and is solved as given; see the lines on standard error"
    )
    code, out, err = run(capsys, "check", THREE)
    assert code == EXIT_OK and err == [] and "warning" not in out


def test_check_refuses_a_bad_file_like_solve(capsys, tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(THREE.read_text().replace("length = 1.2\ntip_mass = 15.0", "length = -1"))
    line = refused(capsys, "check", bad)
    assert line == f"flexmodes: error: {bad}: links[2].length: found -1; allowed: a number > 0"


# -------------------------------------------------------------------------------------------
# names are data: control characters escaped on the terminal

HOSTILE_NAME = "evil\x1b[2J\x1b[31m red\nflexmodes: error: forged\u202e"
SHOWN = "evil\\x1b[2J\\x1b[31m red\\nflexmodes: error: forged\\u202e"


def _hostile(tmp_path: Path, name: str = "case.toml") -> Path:
    case = tmp_path / name
    text = ONE.read_text().replace(
        'name = "slender steel cantilever"', f"name = {json.dumps(HOSTILE_NAME)}"
    )
    case.write_text(text)
    return case


def test_a_hostile_case_name_is_escaped_in_the_table_and_the_summary(capsys, tmp_path) -> None:
    case = _hostile(tmp_path)
    for command in ("solve", "check"):
        code, out, err = run(
            capsys, command, case, *(["--modes", "2"] if command == "solve" else [])
        )
        assert code == EXIT_OK and err == []
        assert "\x1b" not in out and "\u202e" not in out
        assert out.splitlines()[0].startswith(SHOWN + ": ")
        assert not any(line.startswith("flexmodes: error: forged") for line in out.splitlines())


def test_the_json_document_keeps_the_name_as_data(capsys, tmp_path) -> None:
    code, out, _ = run(capsys, "solve", _hostile(tmp_path), "--modes", "1", "--json")
    assert code == EXIT_OK and "\x1b" not in out
    assert json.loads(out)["case"] == HOSTILE_NAME


def test_a_hostile_file_name_and_key_are_escaped_in_messages(capsys, tmp_path) -> None:
    case = _hostile(tmp_path, "evil\x1b[31m\nname.toml")
    # an unknown top-level key whose name clears the screen
    case.write_text('"key\\u001b[2J" = 1\n' + case.read_text())
    line = refused(capsys, "check", case)
    assert "\x1b" not in line
    assert line.startswith(f"flexmodes: error: {tmp_path}/evil\\x1b[31m\\nname.toml: key\\x1b[2J: ")


# -------------------------------------------------------------------------------------------
# the angles reduced modulo 360 degrees before radians


def test_angles_1e20_give_exactly_the_frequencies_of_280_degrees(capsys) -> None:
    """1e20 = 277777777777777777 * 360 + 280 exactly; before, the conversion to radians came
    first and --angles 1e20 gave f1 = 0.358 Hz instead of 0.240 Hz."""
    code, huge, _ = run(capsys, "solve", TWO, "--angles", "1e20", "--modes", "4", "--json")
    code2, plain, _ = run(capsys, "solve", TWO, "--angles", "280", "--modes", "4", "--json")
    assert code == code2 == EXIT_OK
    huge_doc, plain_doc = json.loads(huge), json.loads(plain)
    assert huge_doc["frequencies_hz"] == plain_doc["frequencies_hz"]
    assert huge_doc["angles_deg"] == [0.0, 280.0]
    assert 0.2398 < huge_doc["frequencies_hz"][0] < 0.2400


# -------------------------------------------------------------------------------------------
# Ctrl-C


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


@pytest.mark.parametrize(
    ("command", "target"),
    [
        (["solve", THREE], (analytic, "solve")),
        (["check", THREE], ("flexmodes.summary", "summarise")),
        (["report", "--suite", "quick", "--out", "OUT"], ("validation.command", "report_command")),
    ],
    ids=["solve", "check", "report"],
)
def test_ctrl_c_is_status_130_and_one_line_for_every_command(
    capsys, monkeypatch, tmp_path, command, target
) -> None:
    owner, name = target
    module = importlib.import_module(owner) if isinstance(owner, str) else owner
    monkeypatch.setattr(module, name, _interrupt)
    args = [str(tmp_path / "out") if a == "OUT" else a for a in command]
    line = refused(capsys, *args, status=EXIT_INTERRUPTED)
    assert line == "flexmodes: interrupted"


def test_ctrl_c_in_a_real_process_is_status_130_without_a_traceback(tmp_path) -> None:
    """SIGINT to a running ``flexmodes solve``: one line, status 130. The solve is made long
    (a made-up solver that sleeps) so that the signal lands inside it, after the imports."""
    script = tmp_path / "slow.py"
    script.write_text(
        "import sys, time\n"
        "import analytic\n"
        "from flexmodes.cli import main\n"
        "def slow(*a, **k):\n"
        "    print('solving', flush=True)\n"
        "    time.sleep(60)\n"
        "analytic.solve = slow\n"
        f"sys.exit(main(['solve', {str(THREE)!r}]))\n"
    )
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert proc.stdout.readline() == "solving\n"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXIT_INTERRUPTED
    assert err.splitlines() == ["flexmodes: interrupted"]
    assert "Traceback" not in err
