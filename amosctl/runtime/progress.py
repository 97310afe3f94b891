"""What the live panel shows of a running loop, and how often it is told.

The loop never prints; it hands a :class:`Progress` to the caller's ``on_progress`` callback (the CLI
draws it). Redrawing every 37 ms step would cost more than the step, so :class:`ProgressReporter` limits
the reports to one per ``loop.panel_interval_s`` of wall time, except where a report is forced.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from amosctl.runtime.behaviour import Drive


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
