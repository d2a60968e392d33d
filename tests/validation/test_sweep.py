"""Sweeps: ``analytic.sweep_stiffness`` against closed forms, ``flexmodes sweep`` (CSV, JSON,
figure, one-line refusals of bad ranges), modes tracked by MAC across a sweep, the progress
bars' fixed totals, and ``flexmodes cases``."""

from __future__ import annotations

import csv
import io
import json
import math
import re

import numpy as np
import pytest

import analytic
from flexmodes.cases import load_case
from flexmodes.cli import main
from flexmodes.model import Joint, Link, Manipulator, Material, Rectangle, stations
from flexmodes.results import ModalResult
from validation.bundled import case_names, case_path, cases_dir
from validation.command import report_command
from validation.runner import Progress
from validation.studies.joint_flexibility import track_modes

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)
L = 1.0
BEAM = Link(length=L, material=STEEL, section=Rectangle(width=0.02, thickness=0.01))
CANTILEVER = Manipulator(name="cantilever", links=(BEAM,), joints=(Joint(),))

#: beta L of the first bending mode of a clamped-free and of a pinned-free Euler-Bernoulli
#: beam (Blevins, Formulas for Natural Frequency and Mode Shape, table 8-1: 1.87510407 and
#: 3.92660231); f = (beta L)^2 / (2 pi L^2) sqrt(E I / (rho A)).
CLAMPED, PINNED = 1.87510407, 3.92660231
#: The table's eight digits, squared.
TABLE_RTOL = 2e-8
#: The exact solver refines each root to 1e-12; its two entry points share it.
SAME_SOLVER_RTOL = 1e-12
TWO_LINK = load_case(cases_dir() / "two_link_paper.toml")


def _beam_hz(beta_l: float) -> float:
    return beta_l**2 / (2 * math.pi * L**2) * math.sqrt(BEAM.EI / BEAM.rhoS)


def test_sweep_stiffness_meets_the_pinned_and_clamped_limits():
    # k = 0: a pin (a rigid-body mode at 0 Hz, then the pinned-free beam); k -> infinity:
    # the clamped beam, shifted by about E I / (k L) (here 1.75e-12)
    f = analytic.sweep_stiffness(CANTILEVER, [0.0, 1e14], theory="euler-bernoulli", modes=2)
    assert f[0, 0] == 0.0
    assert f[0, 1] == pytest.approx(_beam_hz(PINNED), rel=TABLE_RTOL)
    assert f[1, 0] == pytest.approx(_beam_hz(CLAMPED), rel=TABLE_RTOL)


def test_sweep_stiffness_is_the_solver_at_each_stiffness_and_never_falls():
    k = np.logspace(1, 9, 9)
    f = analytic.sweep_stiffness(TWO_LINK, k, joints=(1, 2), modes=4)
    for i in (0, 4, 8):
        arm = TWO_LINK.with_joint_stiffness(1, k[i]).with_joint_stiffness(2, k[i])
        expected = analytic.solve(arm, modes=4).frequencies_hz
        np.testing.assert_allclose(f[i], expected, rtol=SAME_SOLVER_RTOL)
    assert np.all(np.diff(f, axis=0) >= -SAME_SOLVER_RTOL * f[1:])  # Rayleigh


@pytest.mark.parametrize(
    ("stiffness", "joints", "match"),
    [([-1.0], (1,), "stiffness"), ([np.nan], (1,), "stiffness"), ([1.0], (3,), "joints")],
)
def test_sweep_stiffness_refuses_bad_input(stiffness, joints, match):
    with pytest.raises(ValueError, match=match):
        analytic.sweep_stiffness(TWO_LINK, stiffness, joints=joints)


def test_flexmodes_sweep_writes_csv_json_and_a_figure(tmp_path, capsys):
    case = str(case_path("two_link_paper"))
    prefix = tmp_path / "k"
    code = main(
        [
            "sweep",
            case,
            "--joint",
            "1",
            "--stiffness",
            "1e2:1e8:7",
            "--modes",
            "3",
            "--out",
            str(prefix),
            "--figure",
            str(tmp_path / "k.png"),
        ]
    )
    assert code == 0
    with open(prefix.with_suffix(".csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["k_T N m/rad", "mode 1 Hz", "mode 2 Hz", "mode 3 Hz"]
    values = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(values[:, 0], np.logspace(2, 8, 7))
    expected = analytic.sweep_stiffness(TWO_LINK, values[:, 0], modes=3)
    np.testing.assert_allclose(values[:, 1:], expected, rtol=SAME_SOLVER_RTOL)
    doc = json.loads(prefix.with_suffix(".json").read_text())
    assert doc["kind"] == "stiffness" and doc["joints"] == [1] and len(doc["rows"]) == 7
    assert (tmp_path / "k.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "7 points written" in capsys.readouterr().err

    code = main(["sweep", case, "--angles", "0:180:5", "--out", str(tmp_path / "p")])
    assert code == 0
    doc = json.loads((tmp_path / "p.json").read_text())
    np.testing.assert_allclose(
        np.array(doc["rows"])[:, 1:],
        analytic.sweep(TWO_LINK, np.linspace(0, 180, 5)[:, None], modes=6),
        rtol=SAME_SOLVER_RTOL,
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["--joint", "1", "--stiffness", "1e2:1e1:10"],
        ["--joint", "1", "--stiffness", "0:1e3:10"],
        ["--joint", "1", "--stiffness", "a:b:c"],
        ["--joint", "1", "--stiffness", "1e2:1e3"],
        ["--joint", "1", "--stiffness", "1e2:1e3:1"],
        ["--joint", "1", "--stiffness", "1e2:inf:10"],
        ["--joint", "3", "--stiffness", "1e2:1e3:10"],
        ["--joint", "1"],
        ["--stiffness", "1e2:1e3:10"],
        ["--angles", "0:nan:10"],
        ["--angles", "0:90:10,0:90:10"],
        ["--angles", "0:90:10", "--posture", "10"],
        [],
        ["--angles", "0:90:10", "--modes", "0"],
    ],
)
def test_bad_sweep_requests_are_refused_with_one_line(argv, capsys, tmp_path):
    code = main(["sweep", str(case_path("two_link_paper")), *argv, "--out", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexmodes: error:") and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def _result(shapes: np.ndarray, f: np.ndarray) -> ModalResult:
    st = stations(TWO_LINK)
    return ModalResult(
        case="t",
        solver="analytic",
        theory="timoshenko",
        angles_deg=TWO_LINK.angles_deg,
        frequencies_hz=f,
        points=st.points,
        link=st.link,
        shapes=shapes,
    )


def test_modes_are_tracked_by_their_shapes_through_a_crossing():
    rng = np.random.default_rng(3)
    p = len(stations(TWO_LINK).points)
    q, _ = np.linalg.qr(rng.standard_normal((2 * p, 3)))
    a, b, c = (q[:, i].reshape(p, 2) for i in range(3))
    # shape b rises through shape a between the second and third point; c enters from above
    steps = [
        (np.stack([a, b]), [1.0, 2.0]),
        (np.stack([a, b]), [1.5, 1.9]),
        (np.stack([b, a]), [1.8, 2.1]),
        (np.stack([b, c]), [1.9, 2.5]),
    ]
    labels = track_modes([_result(s, np.array(f)) for s, f in steps], modes=2)
    np.testing.assert_array_equal(labels, [[0, 1], [0, 1], [1, 0], [1, 2]])


def test_a_progress_stage_has_a_fixed_total():
    stream = io.StringIO()
    bars = Progress(stream=stream)
    with bars.stage("solving", 5):
        for _ in range(8):  # more steps than planned never raise the total
            bars.step()
    with bars.stage("fewer", 4):
        bars.step()  # a stage that needed fewer is completed when it ends
    text = stream.getvalue()
    assert set(re.findall(r"solving: .*?(\d+)/(\d+)", text)) <= {(str(n), "5") for n in range(6)}
    assert "fewer: 100%" in text and "4/4" in text


@pytest.mark.slow
def test_a_report_shows_one_bar_per_stage_and_ends_with_the_file_to_open(tmp_path):
    suite = tmp_path / "tiny.toml"
    suite.write_text(
        'name = "tiny"\nmodes = 3\n[theories]\ncase = "two_link_paper.toml"\n'
        'thickenings = [10]\npostures = [[45]]\ntheories = ["timoshenko", "euler-bernoulli"]\n'
    )
    stream = io.StringIO()
    code = report_command(
        suite=str(suite), out=tmp_path / "rep", jobs=1, progress=True, stream=stream
    )
    assert code == 0
    text = stream.getvalue()
    totals: dict[str, set[str]] = {}
    for desc, total in re.findall(r"([A-Za-z][\w -]*?): +\d+%\|[^|]*\| *\d+/(\d+)", text):
        totals.setdefault(desc.strip(), set()).add(total)
    assert {"Theories compared", "figures", "writing"} <= set(totals)
    assert all(len(t) == 1 for t in totals.values()), totals
    assert text.strip().splitlines()[-1].endswith(str(tmp_path / "rep" / "index.html"))


def test_flexmodes_cases_lists_and_prints_the_bundled_cases(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out
    for name in case_names():
        assert name in out
    assert "three_link_industrial  3 links" in out
    assert main(["cases", "two_link_paper"]) == 0
    text = capsys.readouterr().out
    assert text == case_path("two_link_paper").read_text()
    assert main(["cases", "no_such_arm"]) == 2
    assert "no bundled case" in capsys.readouterr().err
