"""Exact frequency sensitivities against central differences of the exact solver.

Step and tolerance from the truncation/rounding balance: the central difference of f(p)
errs by about eps_f f / h (rounding: the exact solver's frequencies carry a relative error
eps_f of about 1e-13 at its default rtol) plus f''' h^2 / 6 (truncation; with derivatives of
relative size O(1) per relative step, f''' ~ f / p^3). The sum is least near
h = (3 eps_f)^(1/3) p ~ 7e-5 p; with h = 1e-4 p (1e-4 rad for angles) both terms are about
1e-9 f / p, measured 1e-9 to 3e-8 of the largest derivative. The tolerance 1e-6 of the largest
derivative leaves a factor 30 and would still catch a wrong factor or sign at once.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import analytic
from analytic.sensitivity import frequency_sensitivities, parse_key
from flexmodes import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"
RELATIVE_STEP = 1e-4
ANGLE_STEP_DEG = math.degrees(1e-4)
FD_RTOL = 1e-6
KEYS = (
    "joints[1].stiffness",
    "joints[2].stiffness",
    "links[2].tip_mass",
    "links[1].tip_inertia",
    "joints[1].angle_deg",
    "joints[2].angle_deg",
    "joints[0].angle_deg",
)


def _with(arm, key: str, value: float):
    p = parse_key(key, arm)
    if key.startswith("joints"):
        joints = list(arm.joints)
        joints[p.index] = replace(joints[p.index], **{p.kind: value})
        return replace(arm, joints=tuple(joints))
    links = list(arm.links)
    links[p.index] = replace(links[p.index], **{p.kind: value})
    return replace(arm, links=tuple(links))


def _value(arm, key: str) -> float:
    p = parse_key(key, arm)
    owner = arm.joints[p.index] if key.startswith("joints") else arm.links[p.index]
    return float(getattr(owner, p.kind))


@pytest.mark.parametrize("theory", ["timoshenko", "inextensible"])
def test_sensitivities_match_central_differences(theory: str) -> None:
    arm = (
        load_case(CASES / "three_link_industrial.toml")
        .with_joint_stiffness(2, 2e5)
        .with_joint_stiffness(3, 5e4)
    )
    modes = 6
    exact = frequency_sensitivities(arm, theory=theory, modes=modes, parameters=KEYS)

    def f(a) -> np.ndarray:
        return analytic.solve(a, theory=theory, modes=modes).frequencies_hz

    np.testing.assert_allclose(exact.frequencies_hz, f(arm), rtol=1e-13)
    for k, key in enumerate(KEYS):
        v = _value(arm, key)
        h = ANGLE_STEP_DEG if key.endswith("angle_deg") else RELATIVE_STEP * v
        fd = (f(_with(arm, key, v + h)) - f(_with(arm, key, v - h))) / (2 * h)
        scale = np.abs(fd).max()
        if key == "joints[0].angle_deg":  # theta_1 moves nothing
            assert np.all(exact.derivatives[:, k] == 0.0) and scale < 1e-9
            continue
        np.testing.assert_allclose(exact.derivatives[:, k], fd, rtol=0, atol=FD_RTOL * scale)


def test_bad_keys_are_refused() -> None:
    arm = load_case(CASES / "three_link_industrial.toml")
    with pytest.raises(ValueError, match=r"links\[0\]\.stiffness"):
        frequency_sensitivities(arm, modes=2, parameters=["links[0].stiffness"])
    with pytest.raises(ValueError, match=r"joints\[5\]"):
        frequency_sensitivities(arm, modes=2, parameters=["joints[5].stiffness"])
    with pytest.raises(ValueError, match="rigid"):
        frequency_sensitivities(arm, modes=2, parameters=["joints[1].stiffness"])
