"""The two exact methods check each other: the paper's block characteristic matrix (its
determinant's roots) and the dynamic stiffness with Wittrick-Williams counting share only the
member basis of analytic.member.basis, so their agreement tests the assembly, the root finding and
the mode shapes of each.

Every case in cases/, every theory, the postures 0, 45 and 90 degrees (theta_2 ... theta_n all
set to that angle) and, in each case's own posture, every joint (the shoulder too) elastic with
k_T from 1e2 to 1e11 N m/rad.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import analytic
from flexmodes import load_case

CASES = sorted((Path(__file__).resolve().parents[2] / "cases").glob("*.toml"))
THEORIES = ("timoshenko", "euler-bernoulli", "inextensible")
MODES = 20

#: Frequencies of the two methods: each is accurate to about 1e-13 on these cases (the
#: closed-form tests of either method); 1e-9 is the agreement asked of them.
FREQ_RTOL = 1e-9

#: Mode shapes sampled at the common stations: MAC of two accurate shapes of a simple root
#: differs from 1 by the square of their errors, far below this.
MAC_MIN = 0.999999

#: Frequencies closer than this (relative) form one cluster whose modes may be any basis of
#: their span (rigid-body modes of several pins, repeated roots).
CLUSTER_RTOL = 1e-7


def _variants(path: Path) -> list[tuple[str, object]]:
    base = load_case(path)
    out = [("as given", base)]
    if base.n_links > 1:
        for angle in (0.0, 45.0, 90.0):
            out.append((f"posture {angle:g}", base.with_angles([angle] * (base.n_links - 1))))
    for k in (1e2, 1e5, 1e8, 1e11):
        manip = base
        for i in range(1, base.n_links + 1):
            manip = manip.with_joint_stiffness(i, k)
        out.append((f"k_T {k:g}", manip))
    return out


def _cluster_mac(freqs: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each mode, the share of b's shape in the span of a's shapes of its cluster (the
    plain MAC for an isolated mode). a, b: shape (m, d)."""
    out = np.empty(freqs.size)
    for i, f in enumerate(freqs):
        near = np.flatnonzero(np.abs(freqs - f) <= CLUSTER_RTOL * max(abs(f), 1e-300))
        if f == 0.0:
            near = np.flatnonzero(freqs == 0.0)
        q, _ = np.linalg.qr(a[near].T)
        v = b[i] / np.linalg.norm(b[i])
        out[i] = float(np.sum((q.T @ v) ** 2))
    return out


@pytest.mark.parametrize("theory", THEORIES)
@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_paper_and_dynamic_stiffness_agree(path: Path, theory: str) -> None:
    for label, manip in _variants(path):
        ds = analytic.solve(manip, theory=theory, modes=MODES, method="dynamic-stiffness")
        pa = analytic.solve(manip, theory=theory, modes=MODES, method="paper")
        f_ds, f_pa = ds.frequencies_hz, pa.frequencies_hz
        zero = (f_ds == 0.0) | (f_pa == 0.0)
        np.testing.assert_array_equal(f_ds[zero], f_pa[zero], err_msg=label)
        rel = np.abs(f_ds[~zero] / f_pa[~zero] - 1.0)
        assert rel.max(initial=0.0) < FREQ_RTOL, (label, rel.max())
        a = ds.shapes.reshape(MODES, -1)
        b = pa.shapes.reshape(MODES, -1)
        mac = np.minimum(_cluster_mac(f_ds, a, b), _cluster_mac(f_pa, b, a))
        assert mac.min() > MAC_MIN, (label, int(mac.argmin()), mac.min())
