"""Climbing a step with the backbone joint (paper section 3, Figure 11; Goldschmidt et al. 2012): the
ultrasonic sensors see the step, the reactive backbone control leans the front segment up (after its
delay), the front legs reach the top, the local leg control supports the body, and the robot gets on top.
Without the backbone the front legs never get over the edge. The simulated body (2.9 N m servos, lpz
geometry: docs/original-code.md#simulated-body-lpz) climbs at most 9.5 cm fully; from 10 cm on (the paper's
11 cm) the central box rests on the edge while the hind legs stand on the floor behind it
(docs/controller-choices.md#climbing-and-stepping-down-measured)."""

from __future__ import annotations

import numpy as np
import pytest
from walk_helpers import walk

from amosctl.drivers.sim import load_world
from amosctl.profile import load_profile

PROFILE = "climb"  # the shipped climbing set-up: step-9cm, climbing_wave (MI 0.03), body lift 40, backbone on
MI = load_profile(PROFILE).profile.gaits["climbing_wave"]
STEPS = 2400  # 89 s


@pytest.mark.slow
def test_climbs_the_9cm_step_with_the_backbone_and_not_without() -> None:
    step = load_world("step-9cm").objects[0]
    edge = step.center[0] - step.size[0] / 2
    top = step.center[2] + step.size[2] / 2
    with_bj = walk("step-9cm", MI, STEPS, profile=PROFILE, switches=(("backbone", True),))
    without = walk("step-9cm", MI, STEPS, profile=PROFILE, switches=(("backbone", False),))
    # the backbone leaned the front up (motor command well above its rest) while approaching
    assert with_bj.command_deg[:, 18].max() > 30.0
    assert without.command_deg[:, 18].max() < 0.0
    # on top: the trunk's rear end is past the edge and every foot stands on the step
    rear = with_bj.trunk[:, 0] - 0.215  # trunk centre -> rear face (lpz: 0.31 m central box from x +0.095)
    on_top = np.flatnonzero(rear > edge + 0.02)
    assert on_top.size > 0
    k = on_top[0] + 100
    assert np.all(with_bj.foot[k, :, 2] > top), with_bj.foot[k, :, 2]
    # without the backbone it stays in front of the step
    assert without.trunk[:, 0].max() + 0.215 < edge + 0.05
