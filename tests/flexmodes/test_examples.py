"""The documented examples (examples/, docs/MODAL_MODELS.md) run and say what they claim."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_frf_example(tmp_path) -> None:
    out = _load("frf_elbow_torque").main(str(tmp_path / "frf.png"))
    poles, zeros = out["poles"], out["zeros"]
    assert np.all(poles[:3] <= zeros) and np.all(zeros <= poles[1:])
    errs = out["errors"]
    assert errs["8 fem modes + static correction"] < 1e-4 < errs["8 fem modes"]
    assert (tmp_path / "frf.png").stat().st_size > 10_000


def test_state_space_example(tmp_path) -> None:
    out = _load("state_space_model").main(str(tmp_path))
    assert out["state_space"].A.shape == (12, 12)
    assert out["table"].mac[1:].min() > 0.9
    assert (tmp_path / "arm_ss.mat").exists() and (tmp_path / "arm_ss.npz").exists()


def test_identification_example() -> None:
    out = _load("identify_joint_and_payload").main()
    for fit, true in zip(out["result"].fitted, out["truth"], strict=True):
        assert fit.ci95[0] <= true <= fit.ci95[1]
