"""The default mesh gives the first ten frequencies of every bundled case to 1e-6 of converged.

Converged: Richardson-extrapolated from 2x and 4x the default mesh, f* = (16 f_4N - f_2N) / 15
(h^4 convergence is asserted in test_convergence.py). Every case file, all three theories; the
multi-link arms also at theta_2..theta_n = 0, 45 and 90 deg and, for the three-link arm, at the
paper's postures (45, 90) and (90, -90).

How DEFAULT_ELEMENTS was chosen: the same comparison at 64, 96, 128, 160 and 192 elements a link
(references from 512 and 1024) gave worst errors 3.3e-5, 6.5e-6, 2.0e-6, 8.4e-7 and 4.1e-7, all
from the 10th mode of the single slender cantilevers (the 10th bending mode, b ~ 30, on the
inextensible theory); the multi-link arms were below 2e-7 at 64 elements. 192 keeps a factor 2.5
of margin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fem
from flexmodes.cases import load_case

CASES = Path(__file__).resolve().parents[2] / "cases"

#: The accuracy the issue asks of the default mesh.
TARGET = 1e-6


def _configurations():
    for path in sorted(CASES.glob("*.toml")):
        man = load_case(path)
        yield pytest.param(man, id=path.stem)
        if man.n_links > 1:
            for a in (0.0, 45.0, 90.0):
                yield pytest.param(man.with_angles([a] * (man.n_links - 1)), id=f"{path.stem}@{a}")
        if man.n_links == 3:
            for posture in ((45.0, 90.0), (90.0, -90.0)):
                yield pytest.param(man.with_angles(list(posture)), id=f"{path.stem}@{posture}")


def _frequencies(man, theory: str, elements: int) -> np.ndarray:
    return fem.eigen(fem.assemble(man, theory=theory, elements=elements), modes=10).frequencies_hz


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli", "inextensible"])
@pytest.mark.parametrize("man", list(_configurations()))
def test_default_mesh_is_within_1e6_of_converged(man, theory):
    n = fem.DEFAULT_ELEMENTS
    f = _frequencies(man, theory, n)
    reference = (16.0 * _frequencies(man, theory, 4 * n) - _frequencies(man, theory, 2 * n)) / 15
    error = np.abs(f / reference - 1.0)
    assert np.all(error < TARGET), f"worst {error.max():.2e} at mode {error.argmax() + 1}"


@pytest.mark.xfail(
    strict=True,
    reason="known limit, not fixed: two thin links (L/h ~ 500) carrying a thick one (L/h = 5.7, "
    "E I 1e6 times theirs); the eigenvectors carry rounding whose strain energy in the thick "
    "link grows with the mesh, so the soft modes (0.06 Hz) drift: 2e-7 at 32 el/link, 5e-4 "
    "at 192, 10 % at 512. Seen in 4 of 300 random arms. The stiffness ratio alone does not "
    "predict it (a three-link arm on 1e2 N m/rad springs, as contrasted, is accurate to 3e-10 "
    "at 512 el/link), so no warning is raised either",
)
def test_default_mesh_on_thin_links_carrying_a_thick_one() -> None:
    """Reference: 32 el/link, where rounding has not set in yet: 16 and 32 differ by 3e-6 at
    most (the 4th mode), so with h^4 convergence 32 is within 2e-7 of converged."""
    from flexmodes import Joint, Link, Manipulator, Material, Rectangle

    alu = Material(youngs_modulus=70e9, density=2700.0, poisson_ratio=0.33)

    def link(length: float, h: float, m: float = 0.0, j: float = 0.0) -> Link:
        sec = Rectangle(width=0.03, thickness=h)
        return Link(length=length, material=alu, section=sec, tip_mass=m, tip_inertia=j)

    arm = Manipulator(
        name="thin links, thick link",
        links=(
            link(1.02455, 0.00154),
            link(0.73399, 0.0015655),
            link(0.83055, 0.146695, 1.839, 8.856e-3),
        ),
        joints=(
            Joint(stiffness=5.2344e4),
            Joint(angle_deg=96.666),
            Joint(angle_deg=119.259),
        ),
    )
    coarse = fem.solve(arm, theory="euler-bernoulli", modes=4, elements=16).frequencies_hz
    ref = fem.solve(arm, theory="euler-bernoulli", modes=4, elements=32).frequencies_hz
    np.testing.assert_allclose(coarse, ref, rtol=5e-6)
    default = fem.solve(arm, theory="euler-bernoulli", modes=4).frequencies_hz
    np.testing.assert_allclose(default, ref, rtol=TARGET)
