"""On even ground the calibrated forward models expect the contacts that come: searching and elevation stay
quiet, at most one onset per leg per minute (docs/controller-choices.md#quiet-reflexes-on-flat-ground)."""

from __future__ import annotations

import numpy as np
import pytest
from walk_helpers import walk

from amosctl.robot import LEG_NAMES

MINUTE = 1613  # 60 s of 0.0372 s steps
EDGE_M = 0.4
"""Onsets with the trunk closer than this to the floor's edge (6 m x 3 m) are a leg stepping off the world."""


def _onsets_inside(w, kind: str) -> dict[str, int]:
    x, y = w.trunk[:, 0], w.trunk[:, 1]
    inside = (x > -1.5 + EDGE_M) & (x < 4.5 - EDGE_M) & (np.abs(y) < 1.5 - EDGE_M)
    counts = dict.fromkeys(LEG_NAMES, 0)
    for step, leg in w.onsets(kind):
        counts[leg] += bool(inside[step])
    return counts


@pytest.mark.slow
@pytest.mark.parametrize(
    "mi",
    [
        0.02,
        0.06,
        pytest.param(
            0.19,
            marks=pytest.mark.xfail(
                strict=True,
                reason="R3 loses contact for 2 steps at the end of its stance (its hip rises 10 mm as R2/L3 "
                "touch down and L1 lifts); the modelled rubber couplings halve the onsets but do not keep it "
                "down: docs/controller-choices.md#passive-compliance",
            ),
        ),
    ],
)
def test_at_most_one_reflex_onset_per_leg_per_minute_on_flat(mi: float) -> None:
    w = walk("flat", mi, MINUTE)
    for kind in ("searching_onset", "elevation_onset"):
        counts = _onsets_inside(w, kind)
        assert max(counts.values()) <= 1, (kind, counts)
