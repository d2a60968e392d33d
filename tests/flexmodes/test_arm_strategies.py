"""The shared random-arm strategy draws valid arms over the stated ranges."""

from __future__ import annotations

from arm_strategies import problems
from hypothesis import given, settings

from flexmodes.model import THEORIES


@settings(max_examples=200, derandomize=True, deadline=None)
@given(problems())
def test_drawn_arms_are_valid_and_within_the_ranges(draw) -> None:
    arm = draw.arm
    assert 1 <= arm.n_links <= 6 and 1 <= draw.modes <= 60 and draw.theory in THEORIES
    for link in arm.links:
        assert 4.0 * (1 - 1e-12) <= link.slenderness <= 2000.0 * (1 + 1e-12)
        assert link.tip_mass <= 100.0 * link.mass * (1 + 1e-12)
    for joint in arm.joints:
        assert joint.stiffness is None or 0.0 <= joint.stiffness <= 1e12 * (1 + 1e-12)
