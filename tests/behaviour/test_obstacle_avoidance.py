"""Obstacle avoidance (paper section 2.2, Figure A2 MRC): the front ultrasonic sensors feed the turning MRC,
which reverses the legs on the side away from an obstacle, so the robot turns before it touches a wall and
then walks on. Without the MRC the same walk runs into the walls."""

from __future__ import annotations

import numpy as np
import pytest
from walk_helpers import walk

MI = 0.06
STEPS = 800  # 30 s in the 2.4 m x 2 m arena, starting 0.8 m from an inner wall


def test_ultrasonic_is_silent_with_nothing_in_range() -> None:
    flat = walk("flat", MI, 200, switches=(("obstacle", True),))
    assert flat.ultrasonic.max() == 0.0
    assert np.all(flat.scalar("mrc.turn_left") < -0.99) and np.all(flat.scalar("mrc.turn_right") < -0.99)


@pytest.mark.slow
def test_the_robot_turns_away_before_touching_a_wall_and_keeps_moving() -> None:
    avoid = walk("walls", MI, STEPS, switches=(("obstacle", True),))
    blind = walk("walls", MI, STEPS, switches=(("obstacle", False),))
    # without avoidance it walks into a wall ...
    assert blind.object_contacts.sum() > 50
    # ... with it, it saw the walls (ultrasonic well above 0), turned, and never touched one
    assert avoid.ultrasonic.max() > 0.3
    turning = (avoid.scalar("mrc.turn_left") > 0) | (avoid.scalar("mrc.turn_right") > 0)
    assert 10 < turning.sum() < 0.6 * STEPS  # turns, but does not spin in place
    assert avoid.object_contacts.sum() == 0
    # and it kept walking: path and net displacement
    assert avoid.path_m() > 0.8
    assert np.linalg.norm(avoid.trunk[-1, :2] - avoid.trunk[0, :2]) > 0.5
    # the turn changed the heading by tens of degrees (left, away from the inner wall on the right)
    assert avoid.yaw_deg[-1] - avoid.yaw_deg[0] > 30.0
