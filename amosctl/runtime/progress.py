"""What the live panel shows of a running loop, and how often it is told.

The loop never prints; it hands a :class:`Progress` to the caller's ``on_progress`` callback (the CLI
draws it). Redrawing every 37 ms step would cost more than the step, so :class:`ProgressReporter` limits
the reports to one per ``loop.panel_interval_s`` of wall time, except where a report is forced.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from amosctl.runtime.behaviour import BehaviourSource, Drive
    from amosctl.runtime.observer import BodyObserver
    from amosctl.runtime.reflexes import ReflexMonitor


@dataclass(slots=True)
class Progress:
    """A view of the run for the live panel (read-only)."""

    step: int
    t: float
    wall_s: float
    drive: Drive | None
    distance_m: float | None
    speed_m_s: float | None
    power_w: float | None
    searching: list[bool]
    elevation: list[bool]
    segment: str | None
    phase: str
    """walking, parking, stopping."""


class ProgressReporter:
    """Builds a :class:`Progress` from the run's parts and hands it to ``on_progress``, at most once per
    ``interval_s`` of wall time (``loop.panel_interval_s``); does nothing without a callback."""

    def __init__(
        self,
        on_progress: Callable[[Progress], None] | None,
        *,
        interval_s: float,
        wall_clock: Callable[[], float],
        body: BodyObserver,
        reflexes: ReflexMonitor,
        behaviour: BehaviourSource,
    ) -> None:
        self._on_progress = on_progress
        self._interval_s = interval_s
        self._wall = wall_clock
        self._body = body
        self._reflexes = reflexes
        self._behaviour = behaviour
        self._t0_wall = 0.0
        self._last = -math.inf

    @property
    def enabled(self) -> bool:
        """True when someone is listening (the loop then takes the controller's snapshot every step)."""
        return self._on_progress is not None

    def start(self, t0_wall: float) -> None:
        """The wall time the run started; ``Progress.wall_s`` counts from here."""
        self._t0_wall = t0_wall

    def report(self, step: int, t: float, phase: str) -> None:
        """Report the run after ``step`` steps (``t`` s of body time), unless the last report is recent."""
        if self._on_progress is None:
            return
        now = self._wall()
        if now - self._last < self._interval_s:
            return
        self._last = now
        distance, _ = self._body.distance()
        mission = self._behaviour.mission
        seg = mission.segment if mission is not None else None
        self._on_progress(
            Progress(
                step=step,
                t=t,
                wall_s=now - self._t0_wall,
                drive=self._behaviour.current,
                distance_m=distance,
                speed_m_s=None if distance is None or t <= 0 else distance / t,
                power_w=self._body.power_w,
                searching=list(self._reflexes.searching),
                elevation=list(self._reflexes.elevation),
                segment=None if seg is None else (seg.name or f"segment {mission.index + 1}"),
                phase=phase,
            )
        )
