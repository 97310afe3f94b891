"""Leg elevation (paper Figure 7G-J and Figure 10): a foot that hits an obstacle during swing gets ground
contact the forward model does not expect, E accumulates, and above its threshold the leg is lifted (CTr
up, FTi extended, TC held) to free it. On even ground E stays at the one-step touch-down mismatch."""

from __future__ import annotations

import pytest
from walk_helpers import walk

from amosctl.drivers.sim import load_world
from amosctl.robot import LEG_NAMES


@pytest.mark.slow
@pytest.mark.parametrize(("mi", "steps"), [(0.06, 500), (0.02, 700)])
def test_elevation_fires_for_a_leg_hitting_an_obstacle_in_swing_and_not_on_flat(
    mi: float, steps: int
) -> None:
    flat, course = walk("flat", mi, steps), walk("obstacles-2.5cm", mi, steps)
    local = flat.profile.controller.local_leg
    # flat: never, and E stays far below the threshold
    assert flat.onsets("elevation_onset") == []
    assert flat.signal("E").max() < 0.5 * local.elevation_threshold
    assert flat.object_contacts.sum() == 0
    # obstacles: the legs touch the blocks and at least one leg elevates
    onsets = course.onsets("elevation_onset")
    assert course.object_contacts.sum() > 0 and onsets
    blocks = load_world("obstacles-2.5cm").objects
    radius = 0.015
    ctr_signal = course.signal("ctr")
    for step, leg in onsets:
        i = LEG_NAMES.index(leg)
        foot = course.foot[step, i]
        # in swing: the CTr efference copy said "lift" when the unexpected contact came, or did so within the
        # last 2 steps, while the TC (2 steps behind the CTr, docs/controller-choices.md#layer-timing) still
        # carries the foot forward; the forward model expected no contact
        assert ctr_signal[max(step - 2, 0) : step + 1, i].max() > local.swing_ctr_threshold
        assert course.signal("prediction")[step, i] > 0.0
        # at a block: the foot sphere is within reach of a block's faces
        near = [
            b
            for b in blocks
            if abs(foot[0] - b.center[0]) < b.size[0] / 2 + radius + 0.02
            and abs(foot[1] - b.center[1]) < b.size[1] / 2 + radius + 0.02
        ]
        assert near, f"{leg} elevated at step {step} with its foot at {foot}, away from every block"
        # and the leg is lifted: CTr commanded to the elevation angle
        assert course.command_deg[step, 6 + i] == pytest.approx(local.elevation_ctr_deg, abs=0.5)
    # the front legs, which meet the blocks first, are among them
    assert {leg for _, leg in onsets} & {"R1", "L1"}


@pytest.mark.slow
def test_no_elevation_on_natural_terrain() -> None:
    """Paper Figure 9: on loose, rough and grass only searching adapts the legs, no elevation."""
    for world in ("loose", "rough", "vegetated"):
        w = walk(world, 0.06, 400)
        assert w.onsets("elevation_onset") == [], world
        assert w.signal("E").max() < 0.5 * w.profile.controller.local_leg.elevation_threshold
