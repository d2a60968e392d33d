"""Exact frequency responses of the three-link arm to an elbow motor torque (issue point 3).

The receptance from the elbow torque to the tip's vertical displacement and to the root
strain of link 1, exact from the dynamic stiffness matrix (with a 1 % structural loss
factor), against the modal superposition of 8 fem modes with and without the static
correction, and the exact antiresonances of the collocated torque / elbow-angle pair (the
natural frequencies of the arm with its elbow locked), which interlace with the poles.

Run: python examples/frf_elbow_torque.py [OUT.png]   (writes a figure if a path is given)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import analytic
from flexmodes import load_case
from flexmodes.channels import JointAngle, JointTorque, PointMotion, Strain
from flexmodes.modal import exact_frequency_response, modal_model

CASE = Path(__file__).resolve().parents[1] / "cases" / "three_link_industrial.toml"


def main(out: str | None = None) -> dict:
    arm = load_case(CASE).with_angles([45.0, 90.0]).with_joint_stiffness(2, 2.0e5)
    torque = JointTorque(2)
    outputs = (PointMotion(4, "y"), Strain(1), JointAngle(2))
    f = np.linspace(0.5, 60.0, 600)
    w = 2 * np.pi * f
    exact = exact_frequency_response(
        arm, inputs=(torque,), outputs=outputs, omega=w, loss_factor=0.01
    )
    fem8 = modal_model(arm, solver="fem", modes=8, inputs=(torque,), outputs=outputs, damping=0.005)
    fem8sc = modal_model(
        arm,
        solver="fem",
        modes=8,
        inputs=(torque,),
        outputs=outputs,
        damping=0.005,
        static_correction=True,
    )
    poles = analytic.solve(arm, modes=4).frequencies_hz
    zeros = analytic.solve(arm.with_joint_stiffness(2, None), modes=3).frequencies_hz
    print("poles (Hz):         ", np.array2string(poles, precision=4))
    print("antiresonances (Hz):", np.array2string(zeros, precision=4))
    print("interlaced:", bool(np.all(poles[:3] <= zeros) and np.all(zeros <= poles[1:])))
    # the truncation error of the superpositions, against the undamped exact receptance
    undamped = exact_frequency_response(arm, inputs=(torque,), outputs=outputs, omega=w)
    low = f < 0.8 * poles[0]
    errors = {}
    for name, sc in (("8 fem modes", False), ("8 fem modes + static correction", True)):
        mm = modal_model(
            arm, solver="fem", modes=8, inputs=(torque,), outputs=outputs, static_correction=sc
        )
        h, ref = mm.frequency_response(w[low]).H, undamped.H[low]
        errors[name] = float((np.abs(h - ref) / np.abs(ref).max(axis=0)).max())
        print(f"{name}: largest error below the first resonance {errors[name]:.2e}")
    if out:
        from validation.frf_plots import frf_figure

        fig = frf_figure(
            [exact, fem8.frequency_response(w), fem8sc.frequency_response(w)],
            labels=["exact (eta = 0.01)", "8 fem modes", "8 fem modes + static correction"],
            output=outputs[2],  # the collocated elbow angle: poles and zeros alternate
            input=torque,
            poles_hz=poles,
            zeros_hz=zeros,
        )
        fig.savefig(out, dpi=120)
        print(f"wrote {out}")
    return {"poles": poles, "zeros": zeros, "errors": errors}


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
