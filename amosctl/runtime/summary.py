"""The run summary: what a run did, as numbers a script can compare (``--summary-json``) and a table.

The JSON keys are the table's row names. Distances and speeds need a body that knows its position (the
simulator); on other bodies they are null rather than a guess. Energy comes from the body's own power
figure when it has one, else from current x supply voltage.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from amosctl.jsonable import finite_or_none
from amosctl.robot import LEG_NAMES
from amosctl.runtime.energy import energy_per_metre
from amosctl.runtime.mission import CriterionResult
from amosctl.runtime.outcome import Ended, Parked

_SEGMENT_DIGITS = {"start_s": 4, "duration_s": 4, "distance_m": 4, "path_m": 4, "energy_j": 3, "target": 4}


def _rounded(segment: dict[str, Any]) -> dict[str, Any]:
    """A segment result with its figures rounded as the run's own (no NaN)."""
    digits = _SEGMENT_DIGITS
    return {k: finite_or_none(v, digits[k]) if k in digits else v for k, v in segment.items()}


@dataclass(slots=True)
class RunSummary:
    """Everything ``amosctl run`` reports at the end."""

    driver: str
    profile: str
    world: str | None
    steps: int
    duration_s: float
    wall_s: float
    distance_m: float | None
    forward_m: float | None
    path_m: float | None
    energy_j: float | None
    fell: bool | None
    gait: str
    mi: float
    searching_events: dict[str, int]
    elevation_events: dict[str, int]
    loop: dict[str, Any]
    log: str | None
    ended: Ended
    """Why the run ended (an :class:`~amosctl.runtime.outcome.Ended` value; JSON: its string)."""
    parked: Parked
    """What became of the park (:class:`~amosctl.runtime.outcome.Parked`)."""
    calibration: str | None = None
    mission: str | None = None
    criteria: list[CriterionResult] = field(default_factory=list)
    faults: int = 0
    damage: list[str] = field(default_factory=list)
    timeline: list[dict[str, Any]] = field(default_factory=list)
    """Each change of gait, MI or terrain, ``{t, gait, mi, terrain}``: ``gait``/``mi`` are only the last."""
    segments: list[dict[str, Any]] = field(default_factory=list)
    """Per mission segment: name, ended_by, duration, distance, path, energy, its end condition."""
    park_path_m: float | None = None
    """The park's share of ``path_m``: the segments' paths plus this are the run's path."""
    park_energy_j: float | None = None
    """The park's share of ``energy_j``."""

    @property
    def mean_speed_m_s(self) -> float | None:
        if self.distance_m is None or self.duration_s <= 0:
            return None
        return self.distance_m / self.duration_s

    @property
    def energy_per_m_j(self) -> float | None:
        return energy_per_metre(self.energy_j, self.distance_m)

    @property
    def mission_passed(self) -> bool | None:
        if self.mission is None:
            return None
        return all(c.passed for c in self.criteria)

    def as_dict(self) -> dict[str, Any]:
        """The summary as JSON-ready data (no NaN: unknown values are null)."""
        loop = {k: (finite_or_none(v, 4) if isinstance(v, float) else v) for k, v in self.loop.items()}
        out: dict[str, Any] = {
            "driver": self.driver,
            "profile": self.profile,
            "world": self.world,
            "calibration": self.calibration,
            "steps": self.steps,
            "duration_s": finite_or_none(self.duration_s, 4),
            "wall_s": finite_or_none(self.wall_s, 4),
            "real_time_factor": finite_or_none(self.duration_s / self.wall_s, 2) if self.wall_s > 0 else None,
            "distance_m": finite_or_none(self.distance_m, 4),
            "forward_m": finite_or_none(self.forward_m, 4),
            "path_m": finite_or_none(self.path_m, 4),
            "mean_speed_m_s": finite_or_none(self.mean_speed_m_s, 4),
            "energy_j": finite_or_none(self.energy_j, 3),
            "energy_per_m_j": finite_or_none(self.energy_per_m_j, 3),
            "fell": self.fell,
            "gait": self.gait,
            "mi": finite_or_none(self.mi, 4),
            "searching_events": {leg: self.searching_events.get(leg, 0) for leg in LEG_NAMES},
            "elevation_events": {leg: self.elevation_events.get(leg, 0) for leg in LEG_NAMES},
            "loop": loop,
            "faults": self.faults,
            "damage": list(self.damage),
            "ended": self.ended,
            "parked": self.parked,
            "log": self.log,
            "mission": self.mission,
            "mission_passed": self.mission_passed,
            "criteria": [c.as_dict() for c in self.criteria],
            "timeline": [
                {**e, "t": finite_or_none(e["t"], 4), "mi": finite_or_none(e["mi"], 4)} for e in self.timeline
            ],
            "segments": [_rounded(s) for s in self.segments],
            "park_path_m": finite_or_none(self.park_path_m, 4),
            "park_energy_j": finite_or_none(self.park_energy_j, 3),
        }
        return out
