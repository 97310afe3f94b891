"""Energy per metre per gait (paper Figure 8) on the simulator's yielding grounds (docs/terramechanics.md).

Only what the published ground models produce is asserted (the whole table: ``benchmarks/ground_energy.py``,
docs/simulator.md#yielding-ground). On hard floor and on grass (a drag layer over firm ground) the fast
tripod (MI 0.19) is far cheaper per metre than the slow wave (0.02), as in the paper. On loose ground (fine
gravel by granular RFT) the robot, walking with its body lifted as the paper's did on non-flat ground, gets
stuck at the fast tripod (the paper: stuck most of the time above MI 0.10 on loose ground); it gets stuck at
the slow gaits too, so the paper's "a slow gait is cheaper on loose ground" does not emerge and is not
asserted.
"""

from __future__ import annotations

import pytest
from walk_helpers import walk

STEPS = 540  # 20 s
STUCK_FRACTION = 0.2
"""Stuck: less than this share of the flat-ground distance at the same MI (benchmarks/ground_energy.py)."""


def _energy_per_m(world: str, mi: float) -> float:
    w = walk(world, mi, STEPS)
    assert w.forward_m() > 0.2
    return w.energy_j / w.forward_m()


@pytest.mark.slow
@pytest.mark.parametrize("world", ["flat", "vegetated"])
def test_fast_tripod_costs_less_per_metre_than_the_slow_wave(world: str) -> None:
    tripod, wave = _energy_per_m(world, 0.19), _energy_per_m(world, 0.02)
    assert tripod < 0.75 * wave


@pytest.mark.slow
def test_the_fast_tripod_gets_stuck_in_loose_gravel() -> None:
    flat = walk("flat", 0.19, STEPS).forward_m()
    loose = walk("loose", 0.19, STEPS, profile="rough").forward_m()
    assert flat > 1.0
    assert loose < STUCK_FRACTION * flat
