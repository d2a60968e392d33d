"""The ``flexmodes solve`` command of docs/CASE_FORMAT.md, run as a real process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"
THREE = CASES / "three_link_industrial.toml"


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flexmodes", *args],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        timeout=300,
    )


def test_solve_json_follows_the_contract() -> None:
    out = run("solve", str(THREE), "--angles", "45,90", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["schema"] == "flexmodes.result/1"
    assert doc["case"] == "three-link industrial arm"
    assert doc["solver"] == "analytic" and doc["theory"] == "timoshenko"
    assert doc["angles_deg"] == [0.0, 45.0, 90.0]
    f = doc["frequencies_hz"]
    assert len(f) == 10 and f == sorted(f) and f[0] > 0
    assert "modes" not in doc
    assert doc["elapsed_s"] >= 0


def test_solve_shapes() -> None:
    out = run("solve", str(THREE), "--angles", "45,90", "--json", "--shapes", "--modes", "3")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert len(doc["modes"]) == 3
    mode = doc["modes"][0]
    assert len(mode["points"]) == 63 and len(mode["displacement"]) == 63
    assert mode["link"] == [1] * 21 + [2] * 21 + [3] * 21
    assert mode["frequency_hz"] == doc["frequencies_hz"][0]
    mags = [(dx * dx + dy * dy) ** 0.5 for dx, dy in mode["displacement"]]
    assert max(mags) == pytest.approx(1.0, rel=1e-12)


def test_solve_table() -> None:
    out = run("solve", str(CASES / "cantilever_slender.toml"), "--modes", "12")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "mode" in lines[1] and "frequency (Hz)" in lines[1]
    rows = lines[2:-1]
    assert len(rows) == 12
    kinds = [row.split()[2] for row in rows]
    # a straight cantilever has bending modes and, higher up, its first axial mode
    assert "bending" in kinds and "axial" in kinds


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--angles", "45"], "--angles: found 1 value; allowed: 2 values (theta_2, theta_3)"),
        (["--angles", "a,b"], "--angles: found 'a,b'"),
        (["--modes", "0"], "--modes: found 0"),
        (["--theory", "rayleigh"], "invalid choice: 'rayleigh'"),
        (["--solver", "ansys"], "invalid choice: 'ansys'"),
        (["--elements", "8"], "--elements: found 8"),
    ],
)
def test_bad_options_exit_2_without_traceback(args: list[str], needle: str) -> None:
    out = run("solve", str(THREE), *args)
    assert out.returncode == 2
    assert needle in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_bad_case_file_exits_2_with_its_message(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    text = THREE.read_text().replace(
        "length = 1.2\ntip_mass = 15.0", "length = -1.2\ntip_mass = 15.0"
    )
    assert text != THREE.read_text()
    bad.write_text(text)
    out = run("solve", str(bad))
    assert out.returncode == 2
    assert f"{bad}: links[2].length: found -1.2; allowed: a number > 0" in out.stderr
    assert "Traceback" not in out.stderr
    out = run("solve", str(tmp_path / "missing.toml"))
    assert out.returncode == 2 and "no such file" in out.stderr


def test_exudyn_refuses_inextensible_with_exit_1() -> None:
    out = run("solve", str(THREE), "--solver", "exudyn", "--theory", "inextensible")
    assert out.returncode == 1
    assert "exudyn" in out.stderr and "Traceback" not in out.stderr


def test_a_linear_algebra_breakdown_is_a_solver_failure(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """numpy's LinAlgError is a ValueError; from inside a solver it is not bad input (exit 2,
    "options") but the solver failing (exit 1, named)."""
    import numpy as np

    import analytic
    from flexmodes.cli import main

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    # the solver itself breaks down, so that the hub's mapping (flexmodes.solvers) is used
    monkeypatch.setattr(analytic, "solve", broken)
    assert main(["solve", str(THREE)]) == 1
    err = capsys.readouterr().err
    assert "analytic" in err and "Singular matrix" in err and "options" not in err


def test_an_accuracy_warning_is_one_line_on_stderr_and_the_table_shows_the_estimate(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """A solver that warns (it never prints) is shown as one line, exit 0, with the estimated
    error as a column of the table."""
    import dataclasses
    import warnings

    import flexmodes.solvers
    from flexmodes.cli import main
    from flexmodes.errors import AccuracyWarning
    from flexmodes.results import Accuracy

    real = flexmodes.solvers.solve

    def warning_solver(*args, **kwargs):
        result = real(*args, **kwargs)
        warnings.warn(AccuracyWarning("fem", "estimated error 3e-4 > 1e-6", (2,)), stacklevel=1)
        errors = [1e-13] * (result.n_modes - 1) + [3e-4]
        return dataclasses.replace(result, accuracy=Accuracy(promised=1e-6, frequency_error=errors))

    monkeypatch.setattr(flexmodes.solvers, "solve", warning_solver)
    assert main(["solve", str(THREE), "--modes", "3"]) == 0
    out = capsys.readouterr()
    assert out.err.strip() == "flexmodes: warning: solver fem (mode 2): estimated error 3e-4 > 1e-6"
    assert "est. rel. error" in out.out and "< 1e-12" in out.out and "3.0e-04" in out.out


def test_the_table_shows_fems_backward_errors_beside_its_estimates(capsys) -> None:
    """fem's two indicators both reach the table: the estimate and the backward error, each
    mode's, in the format of the JSON's values (round-off as a bound)."""
    import json

    from flexmodes.cli import main

    assert main(["solve", str(THREE), "--modes", "3", "--solver", "fem"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[1].split()[-4:] == ["rel.", "error", "backward", "error"]
    assert main(["solve", str(THREE), "--modes", "3", "--solver", "fem", "--json"]) == 0
    backward = json.loads(capsys.readouterr().out)["accuracy"]["backward_error"]
    for row, b in zip(table[2:5], backward, strict=True):
        assert row.split()[-1] == ("1e-16" if b < 1e-16 else f"{b:.1e}")
