"""Fit the elbow stiffness and the payload of the three-link arm to measured frequencies
(issue point 6).

The "measurements" are synthetic: the exact first six frequencies of the arm with
k_2 = 2e5 N m/rad and a 15 kg payload, with 0.1 % scatter (seeded); the fit starts from
k_2 = 5e5 and 10 kg. The same as the command line

    flexmodes identify CASE --measured measured.csv --free joints[1].stiffness,links[2].tip_mass

Run: python examples/identify_joint_and_payload.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

import analytic
from flexmodes import load_case
from flexmodes.identify import identify, read_measured, with_parameter

CASE = Path(__file__).resolve().parents[1] / "cases" / "three_link_industrial.toml"
FREE = ("joints[1].stiffness", "links[2].tip_mass")


def main() -> dict:
    truth = with_parameter(load_case(CASE).with_joint_stiffness(2, 2.0e5), FREE[1], 15.0)
    f = analytic.solve(truth, modes=6).frequencies_hz
    rng = np.random.default_rng(20261220)
    std = 1e-3 * f
    measured_hz = f + std * rng.standard_normal(f.size)
    path = Path(tempfile.mkdtemp()) / "measured.csv"
    rows = "\n".join(
        f"{m},{float(v)!r},{float(s)!r}"
        for m, v, s in zip(range(1, 7), measured_hz, std, strict=True)
    )
    path.write_text("mode,frequency_hz,std_hz\n" + rows + "\n", encoding="utf-8")
    measured = read_measured(path)
    start = with_parameter(with_parameter(truth, FREE[0], 5.0e5), FREE[1], 10.0)
    result = identify(start, measured, FREE)
    for fit, true in zip(result.fitted, (2.0e5, 15.0), strict=True):
        lo, hi = fit.ci95
        inside = lo <= true <= hi
        print(f"{fit.key:<22} {fit.value:12.6g}  95 % [{lo:.6g}, {hi:.6g}]  true {true:g} {inside}")
    print("residuals (Hz):", np.array2string(result.residuals_hz, precision=4))
    return {"result": result, "truth": (2.0e5, 15.0)}


if __name__ == "__main__":
    main()
