"""Energy per metre walked: the paper's measure of a gait's efficiency (its Figure 8).

The one definition used by the run summary, mission criteria, ``sim-check`` and the experiments.
"""

from __future__ import annotations

MIN_DISTANCE_M = 1e-3
"""Below this distance (m) energy per metre is not defined (a robot that stood still, or got stuck),
rather than a huge number that would dominate a comparison."""


def energy_per_metre(energy_j: float | None, distance_m: float | None) -> float | None:
    """Energy (J) over distance (m), in J/m; None when either is unknown or the distance is below
    :data:`MIN_DISTANCE_M`."""
    if energy_j is None or distance_m is None or not distance_m >= MIN_DISTANCE_M:
        return None
    return energy_j / distance_m
