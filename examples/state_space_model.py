"""A posture-dependent reduced-order state-space model for control (issue point 4).

Inputs: the shoulder and elbow motor torques; outputs: the elbow angle and the tip's
acceleration in global y. 6 exact modes, 2 % modal damping, the static correction, over a
sweep of the elbow angle with the modes tracked by MAC; written as .npz and MATLAB .mat, and
converted to a python-control StateSpace when python-control is installed.

Run: python examples/state_space_model.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.io

from flexmodes import export, load_case
from flexmodes.channels import JointAngle, JointTorque, PointMotion
from flexmodes.modal import modal_model
from flexmodes.statespace import posture_table, state_space

CASE = Path(__file__).resolve().parents[1] / "cases" / "three_link_industrial.toml"


def main(out_dir: str | None = None) -> dict:
    arm = load_case(CASE).with_joint_stiffness(1, 5.0e5).with_joint_stiffness(2, 2.0e5)
    inputs = (JointTorque(1), JointTorque(2))
    outputs = (JointAngle(2), PointMotion(4, "y", "acceleration"))
    mm = modal_model(
        arm.with_angles([45.0, 90.0]),
        modes=6,
        inputs=inputs,
        outputs=outputs,
        damping=0.02,
        static_correction=True,
    )
    ss = state_space(mm)
    print(f"A {ss.A.shape}, B {ss.B.shape}, C {ss.C.shape}, D {ss.D.shape}")
    print("poles (rad/s):", np.array2string(np.linalg.eigvals(ss.A)[:4], precision=3))
    elbow = np.linspace(30.0, 120.0, 7)
    table = posture_table(
        arm,
        np.column_stack([elbow, np.full(elbow.size, 90.0)]),
        modes=6,
        inputs=inputs,
        outputs=outputs,
        damping=0.02,
    )
    print("tracked frequencies (Hz) over the elbow angle:")
    for a, m in zip(elbow, table.models, strict=True):
        print(f"  theta_2 = {a:5.1f}:", np.array2string(m.omega / (2 * np.pi), precision=3))
    print("smallest MAC to the previous posture:", f"{table.mac.min():.3f}")
    folder = Path(out_dir or tempfile.mkdtemp())
    export.write_npz(folder / "arm_ss.npz", ss.arrays())
    export.write_mat(folder / "arm_ss.mat", table.arrays())
    back = scipy.io.loadmat(folder / "arm_ss.mat")
    print("MATLAB table A:", back["A"].shape, "written to", folder)
    try:
        sys_ = ss.to_control()
        print("python-control:", sys_.nstates, "states, inputs", list(sys_.input_labels))
    except ImportError:
        print("python-control not installed (pip install 'flexmodes[control]')")
    return {"state_space": ss, "table": table}


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
