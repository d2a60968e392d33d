"""The one result type: normalisation, immutability and the JSON document of the contract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexmodes.model import Joint, Link, Manipulator, Material, Rectangle
from flexmodes.results import SCHEMA, ModalResult, make_result, normalise_shapes

STEEL = Material(youngs_modulus=210e9, density=7800.0, poisson_ratio=0.3)


def _arm() -> Manipulator:
    link = Link(length=0.5, material=STEEL, section=Rectangle(width=0.02, thickness=0.001))
    return Manipulator(name="arm", links=(link, link), joints=(Joint(), Joint(angle_deg=90.0)))


def _result(freqs=(1.0, 2.0)) -> ModalResult:
    rng = np.random.default_rng(7)
    m = len(freqs)
    return make_result(
        _arm(),
        solver="analytic",
        theory="timoshenko",
        frequencies_hz=np.array(freqs),
        u_local=rng.normal(size=(m, 2, 21)),
        v_local=rng.normal(size=(m, 2, 21)),
        elapsed_s=0.01,
        axial_energy_fraction=np.full(m, 0.1),
        details={"method": "paper", "residuals": np.array([1e-15, 2e-15])},
    )


def test_shapes_are_unit_and_sign_fixed() -> None:
    r = _result()
    mags = np.linalg.norm(r.shapes, axis=-1).max(axis=-1)
    np.testing.assert_allclose(mags, 1.0, rtol=1e-15)
    flipped = normalise_shapes(-r.shapes)
    np.testing.assert_array_equal(flipped, r.shapes)


def test_local_to_global_uses_absolute_angles() -> None:
    """Link 2 points along +Y (theta_2 = 90 deg): its local axial motion is global Y."""
    u = np.zeros((1, 2, 21))
    u[0, 1] = 1.0
    r = make_result(
        _arm(),
        solver="fem",
        theory="euler-bernoulli",
        frequencies_hz=[3.0],
        u_local=u,
        v_local=np.zeros((1, 2, 21)),
        elapsed_s=0.0,
    )
    np.testing.assert_allclose(r.shapes[0, 21:], np.tile([0.0, 1.0], (21, 1)), atol=1e-15)
    np.testing.assert_allclose(r.shapes[0, :21], 0.0, atol=1e-15)


def test_result_is_immutable() -> None:
    r = _result()
    with pytest.raises(ValueError):
        r.frequencies_hz[0] = 5.0
    with pytest.raises(TypeError):
        r.details["method"] = "x"  # type: ignore[index]


def test_json_document_follows_the_contract() -> None:
    r = _result()
    doc = json.loads(json.dumps(r.to_dict(include_shapes=True), allow_nan=False))
    assert doc["schema"] == SCHEMA
    for key in ("case", "solver", "theory", "angles_deg", "frequencies_hz", "elapsed_s"):
        assert key in doc
    assert doc["angles_deg"] == [0.0, 90.0]
    assert len(doc["modes"]) == 2
    mode = doc["modes"][0]
    assert set(mode) == {"frequency_hz", "points", "displacement", "link"}
    assert len(mode["points"]) == len(mode["displacement"]) == len(mode["link"]) == 42
    assert mode["link"][0] == 1 and mode["link"][-1] == 2
    assert max(np.hypot(*np.array(mode["displacement"]).T)) == pytest.approx(1.0)
    assert "modes" not in r.to_dict()
    back = ModalResult.from_dict(doc)
    np.testing.assert_array_equal(back.shapes, r.shapes)
    np.testing.assert_array_equal(back.frequencies_hz, r.frequencies_hz)


def test_refuses_unordered_frequencies_and_unknown_names() -> None:
    with pytest.raises(ValueError, match="ascending"):
        _result(freqs=(2.0, 1.0))
    with pytest.raises(ValueError, match="solver"):
        ModalResult(
            case="x",
            solver="ansys",
            theory="timoshenko",
            angles_deg=(0,),
            frequencies_hz=[],
            points=np.zeros((0, 2)),
            link=[],
            shapes=[],
        )


def test_result_pickles_for_process_pools() -> None:
    import pickle

    r = _result()
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.shapes, r.shapes)
    assert dict(back.details)["method"] == "paper"
    with pytest.raises(TypeError):
        back.details["method"] = "x"  # type: ignore[index]


def test_accuracy_round_trips_through_json_and_states_whether_it_is_met() -> None:
    import dataclasses

    from flexmodes.results import Accuracy

    acc = Accuracy(
        promised=1e-6,
        frequency_error=[2e-8, np.nan],
        backward_error=[1e-15, 3e-14],
        warnings=(),
    )
    r = dataclasses.replace(_result(), accuracy=acc)
    doc = json.loads(json.dumps(r.to_dict(include_shapes=True), allow_nan=False))
    assert doc["accuracy"]["met"] is True and doc["accuracy"]["frequency_error"][1] is None
    back = ModalResult.from_dict(doc)
    np.testing.assert_array_equal(back.accuracy.frequency_error, acc.frequency_error)
    np.testing.assert_array_equal(back.accuracy.backward_error, acc.backward_error)
    worse = Accuracy(promised=1e-6, frequency_error=[2e-5, 0.0])
    assert not worse.met and worse.backward_error is None
    with pytest.raises(ValueError, match="one entry per mode"):
        dataclasses.replace(_result(), accuracy=Accuracy(promised=1e-6, frequency_error=[0.0]))
