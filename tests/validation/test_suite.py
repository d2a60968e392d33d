"""Study files: the bundled suites declare what the default report shows, bad files are
refused with the file and key path (exit 2, one line, no traceback), and the registry makes a
study one module."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from flexmodes.cli import main
from flexmodes.errors import CaseError
from validation.bundled import SUITES_DIR
from validation.studies import PARTS, registry
from validation.suite import load_suite, parse_suite


def test_the_default_suite_declares_the_papers_studies():
    s = load_suite("default")
    assert s.studies() == [
        "model",
        "theories",
        "arm",
        "shapes",
        "joint_stiffness",
        "solvers",
        "convergence",
    ]
    # Tables 2-6: thickenings 1 ... 100, theta_2 = 0, 45, 90, three theories, ten modes
    th = s.spec("theories")
    assert th.thickenings == (1, 10, 25, 50, 100)
    assert th.postures == ((0,), (45,), (90,))
    assert set(th.theories) == {"timoshenko", "euler-bernoulli", "inextensible"}
    assert th.modes == 10
    # the inputs of both arms are shown
    assert [a.n_links for a in s.spec("model").cases] == [2, 3]
    # three-link postures of the paper
    assert s.spec("arm").postures == ((45, 45), (45, 90), (90, -90), (90, 90))
    # solvers compared on every case and posture of those two studies
    sv = s.spec("solvers")
    assert len(sv.variants) == 5 * 3 + 4
    assert {c.solver for c in sv.candidates} == {"fem", "exudyn", "analytic"}
    # convergence 4 ... 256 elements a link (2 cannot carry the tenth mode), fem and exudyn
    cv = s.spec("convergence")
    assert cv.elements[0] == 4 and cv.elements[-1] == 256
    assert set(cv.solvers) == {"fem", "exudyn"}
    assert set(cv.theories) == {"timoshenko", "euler-bernoulli"}
    # Table 7: 1e2 ... 1e11 N m/rad, >= 4 points a decade, shoulder and elbow together
    w = s.spec("joint_stiffness")
    k = w.grid()
    assert k[0] == pytest.approx(1e2) and k[-1] == pytest.approx(1e11)
    assert np.all(np.diff(np.log10(k)) <= 0.25 + 1e-12)
    assert w.joints == (1, 2) and w.thickenings == (1, 10, 25, 50, 100) and w.modes == 10
    assert set(w.fem_grid()) <= set(k)
    # no text of a study file cites an issue number
    for path in SUITES_DIR.glob("*.toml"):
        assert "issue" not in path.read_text().lower(), path


def test_the_quick_suite_runs_every_study_on_a_smaller_grid():
    q, d = load_suite("quick"), load_suite("default")
    assert q.studies() == d.studies()
    assert len(q.spec("solvers").variants) < len(d.spec("solvers").variants)
    assert len(q.spec("joint_stiffness").grid()) < len(d.spec("joint_stiffness").grid())


def test_every_registered_study_is_one_complete_module():
    studies = registry()
    assert {"model", "arm", "shapes", "joint_flexibility", "posture_map"} <= set(studies)
    for key, study in studies.items():
        assert study.key == key and study.part in PARTS
        for name in ("parse", "run", "planned", "checks", "section"):
            assert callable(getattr(study, name)), (key, name)


def _doc(extra: str = "") -> dict:
    text = (SUITES_DIR / "quick.toml").read_text() + extra
    return tomllib.loads(text)


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["theories"].update(thickness=[1]), "theories.thickness"),
        (lambda d: d["theories"].update(case="missing.toml"), "theories.case"),
        (lambda d: d["theories"].update(postures=[[0, 45]]), "theories.postures[0]"),
        (lambda d: d["theories"].update(postures=[[float("nan")]]), "theories.postures[0][0]"),
        (lambda d: d["theories"].update(thickenings=[1, 0]), "theories.thickenings[1]"),
        (lambda d: d["theories"].update(thickenings=[-2]), "theories.thickenings[0]"),
        (lambda d: d["theories"].update(modes=0), "theories.modes"),
        (lambda d: d["theories"].update(title=3), "theories.title"),
        (lambda d: d["arm"].update(solvers=["fem", "analytic"]), "arm.solvers"),
        (lambda d: d["arm"].update(postures=[[45, float("inf")]]), "arm.postures[0][1]"),
        (lambda d: d["shapes"].update(compare="timoshenko"), "shapes.compare"),
        (lambda d: d["solvers"]["candidates"][0].update(solver="ansys"), "candidates[0].solver"),
        (lambda d: d["solvers"]["candidates"][0].update(method="paper"), "candidates[0].method"),
        (lambda d: d["convergence"].update(elements=[8, 4]), "convergence.elements"),
        (lambda d: d["convergence"].update(elements=[4, 0]), "convergence.elements[1]"),
        (lambda d: d["convergence"].update(targets=[0.0]), "convergence.targets[0]"),
        (
            lambda d: d["convergence"].update(variants=[{"thickening": 0.0}]),
            "convergence.variants[0].thickening",
        ),
        (lambda d: d["joint_stiffness"].update(k_max=10.0), "joint_stiffness.k_max"),
        (lambda d: d["joint_stiffness"].update(k_min=float("nan")), "joint_stiffness.k_min"),
        (lambda d: d["joint_stiffness"].update(joints=[3]), "joint_stiffness.joints[0]"),
        (lambda d: d["joint_stiffness"].update(drop=1.5), "joint_stiffness.drop"),
        (lambda d: d.pop("theories"), "solvers.studies"),
        (
            lambda d: d.update(posture_map={"case": "cantilever_slender.toml"}),
            "posture_map.case",
        ),
        (
            lambda d: d.update(posture_map={"case": "two_link_paper.toml", "theta_2": [0, 180, 1]}),
            "posture_map.theta_2",
        ),
        (
            lambda d: d.update(
                joint_flexibility={"case": "two_link_paper.toml", "k_relative": [10, 1]}
            ),
            "joint_flexibility.k_relative",
        ),
    ],
)
def test_bad_study_files_are_refused_with_the_key(mutate, key):
    doc = _doc()
    mutate(doc)
    with pytest.raises(CaseError) as info:
        parse_suite(doc, source="bad.toml", folder=SUITES_DIR)
    assert key in str(info.value)
    assert "bad.toml" in str(info.value)


@pytest.mark.parametrize(
    "text",
    [
        '[theories]\ncase = "two_link_paper.toml"\npostures = [[nan]]\n',
        '[theories]\ncase = "two_link_paper.toml"\npostures = [[0]]\nthickenings = [0]\n',
        "[theories]\ncase = 1\n",
        "name = 1\n",
        "a = " + "[" * 40 + "]" * 40 + "\n",
    ],
)
def test_a_refused_study_file_exits_2_with_one_line_and_no_traceback(tmp_path, capsys, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["report", "--suite", str(path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexmodes: error:") and "\n" not in err
    assert str(path) in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()  # nothing was computed or written


def test_non_utf8_bytes_in_a_study_file_are_refused(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    assert main(["report", "--suite", str(path)]) == 2
    assert "UTF-8" in capsys.readouterr().err


def test_a_study_file_elsewhere_finds_its_cases_beside_it_or_bundled(tmp_path):
    (tmp_path / "mine.toml").write_text(
        'name = "mine"\n[theories]\ncase = "two_link_paper.toml"\nthickenings = [2]\n'
        "postures = [[30]]\n"
    )
    s = load_suite(tmp_path / "mine.toml")
    assert s.name == "mine" and s.studies() == ["theories"]
    assert s.spec("theories").variants()[0].manipulator.angles_deg == (0.0, 30.0)
    with pytest.raises(CaseError, match="no such study file"):
        load_suite("no-such-suite")
