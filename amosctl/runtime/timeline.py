"""What the run did over time, for its summary: the gait/terrain timeline and one result per mission segment.

The summary's ``gait`` and ``mi`` are the last ones; a ``--gait auto`` run or a mission changes them, so
the summary also lists every change: ``{t, gait, mi, terrain}`` from the behaviour's ``drive`` events
(:mod:`amosctl.runtime.behaviour`; a replay re-emits the recorded ones). ``terrain`` is the class the gait
was chosen for (``--gait auto``), else the ground of the last ``body_lift`` event (a mission segment's or
the profile's ``terrain``), else None.

A mission's segments each get a row: name, why it ended (``MissionProgress.ended_by``; None while
unfinished), duration, straight-line distance, path and energy from the body observer
(:mod:`amosctl.runtime.observer`), taken at the ``segment`` events, and the segment's own end condition
(its target and whether the segment reached it rather than giving up at ``max_duration_s``). Each
segment starts where the last ended and the last ends with the walk, so the segments' paths add up to
the run's path less the park's (easing the legs to the park pose moves the trunk: a few cm and some J
on the simulator), which :meth:`RunTimeline.park` reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from amosctl.runtime.behaviour import BehaviourEvent
from amosctl.runtime.mission import MissionProgress
from amosctl.runtime.observer import BodyObserver


@dataclass(frozen=True, slots=True)
class _Mark:
    """The body's accounts at one instant: where a segment starts or ends."""

    t: float
    position: np.ndarray | None
    path_m: float | None
    energy_j: float | None

    @staticmethod
    def of(t: float, body: BodyObserver) -> _Mark:
        return _Mark(t, body.position_m, body.path_m, body.energy_j)


def _minus(a: float | None, b: float | None) -> float | None:
    """``a - b``, None when either is unknown; a start unknown while the end is known counts from 0."""
    if a is None:
        return None
    return a - (b or 0.0)


class RunTimeline:
    """Collects the gait/terrain changes and the segment boundaries of one run."""

    def __init__(self) -> None:
        self.timeline: list[dict[str, Any]] = []
        """``{t, gait, mi, terrain}`` at each change of one of them (body time, s)."""
        self._ground: str | None = None
        self._segments: list[tuple[int, str, _Mark]] = []
        self._walked: _Mark | None = None

    def update(self, t: float, events: list[BehaviourEvent], body: BodyObserver) -> None:
        """Take a step's behaviour events at body time ``t`` (before the step moves the body)."""
        for ev in events:
            if ev.kind == "segment":
                self._segments.append((int(ev.data["index"]), str(ev.data["name"]), _Mark.of(t, body)))
            elif ev.kind == "body_lift":
                self._ground = ev.data.get("terrain")
            elif ev.kind == "drive":
                self._drive(t, ev.data)

    def walked(self, t: float, body: BodyObserver) -> None:
        """Mark the end of the walk (before the park, whose easing of the legs is no segment's)."""
        self._walked = _Mark.of(t, body)

    def park(self, t: float, body: BodyObserver) -> tuple[float | None, float | None]:
        """(path, energy) from the end of the walk to ``t`` (the run's end): what the park cost."""
        if self._walked is None:
            return None, None
        end = _Mark.of(t, body)
        return _minus(end.path_m, self._walked.path_m), _minus(end.energy_j, self._walked.energy_j)

    def _drive(self, t: float, data: dict[str, Any]) -> None:
        terrain = data.get("terrain") or self._ground
        entry = {"t": t, "gait": data["gait"], "mi": data["mi"], "terrain": terrain}
        last = self.timeline[-1] if self.timeline else None
        if last is None or any(last[k] != entry[k] for k in ("gait", "mi", "terrain")):
            self.timeline.append(entry)

    def segments(self, t: float, body: BodyObserver, mission: MissionProgress | None) -> list[dict[str, Any]]:
        """One result per segment that started, the last one ending where the walk ended (:meth:`walked`),
        or at ``t`` when the walk did not end normally (a driver error)."""
        end = self._walked or _Mark.of(t, body)
        out = []
        for k, (index, name, start) in enumerate(self._segments):
            stop = self._segments[k + 1][2] if k + 1 < len(self._segments) else end
            ended_by = None
            condition: tuple[str, float] | None = None
            if mission is not None:
                if index < len(mission.ended_by):
                    ended_by = mission.ended_by[index]
                seg = mission.mission.segment[index]
                for key in ("duration_s", "distance_m", "until_s"):
                    if getattr(seg, key) is not None:
                        condition = (key, float(getattr(seg, key)))
            distance = None
            if start.position is not None and stop.position is not None:
                distance = float(np.hypot(*(stop.position[:2] - start.position[:2])))
            out.append(
                {
                    "index": index,
                    "name": name,
                    "ended_by": ended_by,
                    "start_s": start.t,
                    "duration_s": stop.t - start.t,
                    "distance_m": distance,
                    "path_m": _minus(stop.path_m, start.path_m),
                    "energy_j": _minus(stop.energy_j, start.energy_j),
                    "end": None if condition is None else condition[0],
                    "target": None if condition is None else condition[1],
                    "reached": None if ended_by is None else ended_by != "max_duration",
                }
            )
        return out
