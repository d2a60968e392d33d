"""Modal exports read back by their own libraries, the result/2 document, posture tables, and
the ``export`` and ``identify`` commands (docs/MODAL_MODELS.md)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io

import analytic
from flexmodes import export, load_case
from flexmodes.channels import (
    BaseRotation,
    JointAngle,
    JointTorque,
    PointForce,
    PointMotion,
    Strain,
    parse_input,
    parse_output,
)
from flexmodes.cli import main
from flexmodes.errors import CaseError
from flexmodes.identify import Measured, identify, read_measured, with_parameter
from flexmodes.modal import exact_frequency_response, modal_data, modal_from_dict, modal_model
from flexmodes.results import SCHEMA, SCHEMA_V2, ModalResult
from flexmodes.statespace import posture_table, state_space

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"
THREE = CASES / "three_link_industrial.toml"
#: UFF dataset 55 stores values as E13.5 ASCII: 6 significant digits.
UFF55_RTOL = 1e-5


def run_main(capsys, *args: str) -> tuple[int, str, str]:
    """The command line in this process (the subprocess test covers the real entry point)."""
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flexmodes", *args],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        timeout=300,
    )


@pytest.fixture(scope="module")
def arm():
    return load_case(THREE).with_joint_stiffness(2, 2e5)


@pytest.fixture(scope="module")
def modes(arm):
    return modal_data(arm, modes=4)


def test_modes_csv_and_npz_read_back(tmp_path, arm, modes) -> None:
    export.write_modes_csv(tmp_path / "m.csv", modes, arm)
    with open(tmp_path / "m.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == modes.n_modes * 3 * 21
    assert tuple(rows[0]) == export.MODE_COLUMNS
    v = np.array([float(r["v"]) for r in rows]).reshape(modes.v.shape)
    np.testing.assert_array_equal(v, modes.v)  # repr: exact round trip
    export.write_npz(tmp_path / "m.npz", export.modes_arrays(modes))
    back = np.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back["bending_moment"], modes.bending_moment)
    np.testing.assert_array_equal(back["modal_mass"], modes.modal_mass)


def test_modes_uff_read_back(tmp_path, arm, modes) -> None:
    import pyuff

    export.write_modes_uff(tmp_path / "m.uff", modes, arm)
    uff = pyuff.UFF(str(tmp_path / "m.uff"))
    assert list(uff.get_set_types()) == [164, 15] + [55] * modes.n_modes
    sets = uff.read_sets()
    nodes = export.station_nodes(arm)
    np.testing.assert_array_equal(sets[1]["node_nums"][-nodes.size :], nodes)
    for j, s in enumerate(sets[2:]):
        np.testing.assert_allclose(s["freq"], modes.frequencies_hz[j], rtol=UFF55_RTOL)
        np.testing.assert_array_equal(s["node_nums"], nodes)
        scale = np.abs(modes.global_displacement[j]).max()
        np.testing.assert_allclose(
            s["r2"], modes.global_displacement[j, :, 1], atol=UFF55_RTOL * scale
        )


def test_frf_uff_csv_mat_read_back(tmp_path, arm) -> None:
    import pyuff

    ins, outs = (JointTorque(2), BaseRotation()), (PointMotion(4, "y"), Strain(1), JointAngle(2))
    fr = exact_frequency_response(
        arm, inputs=ins, outputs=outs, omega=export.frequency_grid(1.0, 40.0, 21), loss_factor=0.01
    )
    export.write_frf_uff(tmp_path / "f.uff", fr, arm)
    sets = pyuff.UFF(str(tmp_path / "f.uff")).read_sets()
    assert [s["type"] for s in sets] == [164, 15] + [58] * 6
    first = sets[2]
    assert first["func_type"] == 4 and first["rsp_node"] == 4 and first["rsp_dir"] == 2
    assert first["ref_node"] == 2 and first["ref_dir"] == 6
    np.testing.assert_allclose(first["x"], fr.frequency_hz, rtol=1e-12)
    np.testing.assert_allclose(first["data"], fr.H[:, 0, 0], rtol=1e-10)
    export.write_frf_csv(tmp_path / "f.csv", fr)
    with open(tmp_path / "f.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 22 and len(rows[0]) == 1 + 2 * 6
    assert complex(float(rows[1][1]), float(rows[1][2])) == fr.H[0, 0, 0]
    export.write_mat(tmp_path / "f.mat", export.frf_arrays(fr))
    back = scipy.io.loadmat(tmp_path / "f.mat")
    np.testing.assert_array_equal(back["H"], fr.H)


def test_state_space_npz_and_mat(tmp_path, arm) -> None:
    mm = modal_model(
        arm,
        modes=5,
        inputs=(JointTorque(2), PointForce(4, "x")),
        outputs=(JointAngle(2), PointMotion(4, "y", "acceleration")),
        damping=0.02,
        static_correction=True,
    )
    ss = state_space(mm)
    export.write_mat(tmp_path / "s.mat", ss.arrays())
    export.write_npz(tmp_path / "s.npz", ss.arrays())
    mat = scipy.io.loadmat(tmp_path / "s.mat")
    npz = np.load(tmp_path / "s.npz")
    for name in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(mat[name], getattr(ss, name))
        np.testing.assert_array_equal(npz[name], getattr(ss, name))
    assert [str(v).strip() for v in mat["input_names"]] == ["torque:2", "force:4:x"]


def test_posture_table_tracks_modes(arm) -> None:
    """Over an elbow sweep the tracked modes keep their identity (MAC near 1 with the
    previous posture) and sign (the input gains change smoothly)."""
    angles = np.column_stack([np.linspace(30.0, 120.0, 7), np.full(7, 90.0)])
    table = posture_table(arm, angles, modes=4, inputs=(JointTorque(2),), outputs=(JointAngle(2),))
    assert table.mac[1:].min() > 0.9
    exact = np.array([analytic.solve(arm.with_angles(a), modes=4).omega for a in angles])
    got = np.array([m.omega for m in table.models])
    np.testing.assert_allclose(np.sort(got, axis=1), exact, rtol=1e-12)
    b = np.array([m.B[4:, 0] for m in table.models])  # the modal input gains
    jumps = np.abs(np.diff(b, axis=0)) / np.abs(b).max(axis=0)
    assert jumps.max() < 0.5  # no sign flip between neighbours
    arrays = table.arrays()
    assert arrays["A"].shape == (7, 8, 8)


def test_result_v2_round_trip_and_v1_unchanged(arm, modes) -> None:
    res = analytic.solve(arm, modes=4)
    v1 = res.to_dict(include_shapes=True)
    assert v1["schema"] == SCHEMA and "modal" not in v1
    v2 = json.loads(json.dumps(res.to_dict(include_shapes=True, modal=modes.to_dict())))
    assert v2["schema"] == SCHEMA_V2
    # every /1 field is there unchanged
    for key, value in json.loads(json.dumps(v1)).items():
        if key != "schema":
            assert v2[key] == value, key
    back = ModalResult.from_dict(v2)
    np.testing.assert_array_equal(back.frequencies_hz, res.frequencies_hz)
    md = modal_from_dict(v2)
    np.testing.assert_array_equal(md.bending_moment, modes.bending_moment)
    np.testing.assert_array_equal(md.participation, modes.participation)
    np.testing.assert_allclose(md.strain(), modes.strain(), rtol=1e-15)


def test_channel_specs(arm) -> None:
    assert parse_input("torque:2", arm) == JointTorque(2)
    assert parse_input("force:tip:y", arm) == PointForce(4, "y")
    assert parse_input("base", arm) == BaseRotation()
    assert parse_output("acc:3:x", arm) == PointMotion(3, "x", "acceleration")
    assert parse_output("strain:1:0.2:0.01", arm) == Strain(1, 0.2, 0.01)
    for bad in ("torque:1", "torque:9", "force:1:x", "force:2:z", "angle"):
        with pytest.raises(CaseError, match=r"--inputs|--outputs"):
            (parse_output if bad == "angle" else parse_input)(bad, arm)


# --------------------------------------------------------------------------------------------
# identification
# --------------------------------------------------------------------------------------------

FREE = ("joints[1].stiffness", "links[2].tip_mass")
TRUE = (2.0e5, 15.0)


def _synthetic(tmp_path: Path, with_std: bool = True) -> Path:
    """The exact first six frequencies of the true arm with 0.1 % noise (seeded)."""
    truth = load_case(THREE).with_joint_stiffness(2, TRUE[0])
    f = analytic.solve(truth, modes=6).frequencies_hz
    noisy = f * (1.0 + 1e-3 * np.random.default_rng(7).standard_normal(f.size))
    lines = ["mode,frequency_hz" + (",std_hz" if with_std else "")]
    for k in range(f.size):
        lines.append(
            f"{k + 1},{float(noisy[k])!r}" + (f",{float(1e-3 * f[k])!r}" if with_std else "")
        )
    path = tmp_path / "measured.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("with_std", [True, False])
def test_identification_recovers_stiffness_and_payload(tmp_path, with_std: bool) -> None:
    measured = read_measured(_synthetic(tmp_path, with_std))
    start = with_parameter(load_case(THREE).with_joint_stiffness(2, 5e5), FREE[1], 10.0)
    result = identify(start, measured, FREE)
    for fit, true in zip(result.fitted, TRUE, strict=True):
        lo, hi = fit.ci95
        assert lo <= true <= hi, (fit, true)
        assert hi - lo < 0.1 * true  # and the interval is informative
    assert not result.warnings


def test_identify_command_json_and_updated_case(tmp_path) -> None:
    path = _synthetic(tmp_path)
    case = tmp_path / "arm.toml"
    text = THREE.read_text(encoding="utf-8").replace(
        "angle_deg = 45.0\n\n[[joints]]\nangle_deg = 45.0",
        "angle_deg = 45.0\nstiffness = 5.0e5\n\n[[joints]]\nangle_deg = 45.0",
    )
    text = text.replace("tip_mass = 15.0", "tip_mass = 10.0")
    case.write_text(text, encoding="utf-8")
    out = run(
        "identify",
        str(case),
        "--measured",
        str(path),
        "--free",
        ",".join(FREE),
        "--json",
        "--out",
        str(tmp_path / "fitted.toml"),
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert set(doc["fitted"]) == set(FREE)
    for key, true in zip(FREE, TRUE, strict=True):
        lo, hi = doc["fitted"][key]["ci95"]
        assert lo <= true <= hi
    assert len(doc["residuals_hz"]) == 6
    updated = load_case(tmp_path / "fitted.toml")
    assert updated.joints[1].stiffness == pytest.approx(doc["fitted"][FREE[0]]["value"])
    assert updated.links[2].tip_mass == pytest.approx(doc["fitted"][FREE[1]]["value"])
    assert "identified" in (tmp_path / "fitted.toml").read_text()  # a comment, layout kept


@pytest.mark.parametrize(
    ("free", "named"),
    [
        ("links[0].stiffness", "links[0].stiffness"),  # unknown key
        ("joints[7].stiffness", "joints[7].stiffness"),  # out of range
        ("joints[1].stiffness", "joints[1].stiffness"),  # a rigid joint has no stiffness
        ("links[2].tip_mass,joints[0].angle_deg", "joints[0].angle_deg"),  # theta_1: no effect
    ],
)
def test_identify_refuses_with_exit_2(tmp_path, capsys, free: str, named: str) -> None:
    path = _synthetic(tmp_path)
    code, _, err = run_main(capsys, "identify", str(THREE), "--measured", str(path), "--free", free)
    assert code == 2, err
    assert named in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_identify_refuses_more_parameters_than_frequencies(tmp_path) -> None:
    path = tmp_path / "two.csv"
    path.write_text("mode,frequency_hz\n1,4.0\n", encoding="utf-8")
    arm = load_case(THREE).with_joint_stiffness(2, 2e5)
    with pytest.raises(CaseError, match="--free"):
        identify(arm, read_measured(path), FREE)
    bad = tmp_path / "bad.csv"
    bad.write_text("mode,freq\n1,4.0\n", encoding="utf-8")
    with pytest.raises(CaseError, match="header"):
        read_measured(bad)


def test_export_command_formats(tmp_path, capsys) -> None:
    code, _, err = run_main(
        capsys, "export", str(THREE), "--out", str(tmp_path / "r.json"), "--modes", "3"
    )
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["schema"] == SCHEMA_V2 and len(doc["modal"]["modes"]) == 3
    code, _, err = run_main(
        capsys,
        "export",
        str(THREE),
        "--what",
        "frf",
        "--inputs",
        "force:tip:y",
        "--outputs",
        "disp:tip:y,strain:1",
        "--fmax",
        "40",
        "--points",
        "30",
        "--out",
        str(tmp_path / "f.uff"),
    )
    assert code == 0, err
    code, _, err = run_main(
        capsys,
        "export",
        str(THREE),
        "--what",
        "statespace",
        "--inputs",
        "force:tip:y",
        "--outputs",
        "acc:tip:y",
        "--modes",
        "4",
        "--damping",
        "0.02",
        "--postures",
        "45,45;50,45",
        "--out",
        str(tmp_path / "s.mat"),
    )
    assert code == 0, err
    assert scipy.io.loadmat(tmp_path / "s.mat")["A"].shape == (2, 8, 8)
    code, _, err = run_main(
        capsys,
        "export",
        str(THREE),
        "--what",
        "frf",
        "--inputs",
        "torque:2",
        "--outputs",
        "disp:tip:y",
        "--out",
        str(tmp_path / "x.csv"),
    )
    assert code == 2 and "--inputs" in err
    code, _, err = run_main(capsys, "export", str(THREE), "--out", str(tmp_path / "x.txt"))
    assert code == 2 and "--out" in err


def test_identification_pairs_measured_modes_by_mac(tmp_path) -> None:
    """A test that missed the third mode numbers the ones it found 1..4: paired by number the
    fit would match them to the wrong model modes; with the measured shapes (sensor points
    on every link, 2 % seeded noise) the MAC pairs them with model modes 1, 2, 4, 5, and the
    fit recovers the true parameters within its intervals."""
    from analytic.modal import displacements_at
    from flexmodes.identify import pair_by_mac, read_shapes

    truth = load_case(THREE).with_joint_stiffness(2, TRUE[0])
    f = analytic.solve(truth, modes=6).frequencies_hz
    found = np.array([0, 1, 3, 4])  # model modes 1, 2, 4, 5
    rng = np.random.default_rng(11)
    link = np.repeat([1, 2, 3], 4)
    x = np.tile([0.3, 0.6, 0.9, 1.2], 3)
    shapes = displacements_at(truth, theory="timoshenko", modes=6, link=link, x=x)[found]
    shapes = shapes * (1.0 + 0.02 * rng.standard_normal(shapes.shape))
    lines = ["mode,link,x_m,ux,uy"]
    for k in range(found.size):
        for p in range(link.size):
            ux, uy = (float(v) for v in shapes[k, p])
            lines.append(f"{k + 1},{link[p]},{float(x[p])!r},{ux!r},{uy!r}")
    (tmp_path / "shapes.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    freq = f[found] * (1.0 + 1e-3 * rng.standard_normal(found.size))
    measured = Measured(mode=np.arange(1, 5), frequency_hz=freq, std_hz=1e-3 * f[found])
    read = read_shapes(tmp_path / "shapes.csv", truth)
    model_mode, mac = pair_by_mac(truth, measured, read)
    np.testing.assert_array_equal(model_mode, found + 1)
    assert mac.min() > 0.99
    start = with_parameter(load_case(THREE).with_joint_stiffness(2, 5e5), FREE[1], 10.0)
    result = identify(start, measured, FREE, shapes=read)
    np.testing.assert_array_equal(result.model_mode, found + 1)
    for fit, true in zip(result.fitted, TRUE, strict=True):
        assert fit.ci95[0] <= true <= fit.ci95[1], (fit, true)
