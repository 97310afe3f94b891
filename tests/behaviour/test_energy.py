"""Energy per metre per gait (paper Figure 8). The simulator reproduces the paper's result on hard and
vegetated ground - the fast tripod (MI 0.19) is the most efficient, far cheaper per metre than the slow wave
(0.02) - but not on loose and rough ground, where the real AMOS II slipped and got stuck at the fast gaits
(fast wave / tetrapod were best there); the simulated gravel does not trap the feet, so the fast tripod stays
cheapest (see ``benchmarks/paper_experiments.py`` for the whole table). Only the reproduced direction is
asserted."""

from __future__ import annotations

import pytest
from walk_helpers import walk

STEPS = 540  # 20 s


def _energy_per_m(world: str, mi: float) -> float:
    w = walk(world, mi, STEPS)
    assert w.forward_m() > 0.2
    return w.energy_j / w.forward_m()


@pytest.mark.slow
@pytest.mark.parametrize("world", ["flat", "vegetated"])
def test_fast_tripod_costs_less_per_metre_than_the_slow_wave(world: str) -> None:
    tripod, wave = _energy_per_m(world, 0.19), _energy_per_m(world, 0.02)
    assert tripod < 0.75 * wave
