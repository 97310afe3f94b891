"""How a run of the control loop ended, as data shared by the loop, the app layer and the summary.

:class:`Ended` and :class:`Parked` are string enums: they compare equal to their values and serialise
as them, so the JSON summary and the logs read the same words as before.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from amosctl.errors import AmosError
    from amosctl.runtime.behaviour import Drive


class Ended(StrEnum):
    """Why a run ended."""

    DURATION = "duration"
    """The requested body time was walked."""
    MISSION = "mission"
    """The mission's last segment ended."""
    CONDITION = "condition"
    """The caller's ``until`` condition became true (e.g. every forward model converged)."""
    FELL = "fell"
    """The body fell and ``loop.stop_on_fall`` is set."""
    INTERRUPTED = "interrupted"
    """SIGINT or SIGTERM."""
    END_OF_STREAM = "end_of_stream"
    """A replay ran out of recorded steps."""
    FAULT = "fault"
    """Driver faults over ``loop.fault_limit`` in a row, or a driver error."""
    WATCHDOG = "watchdog"
    """A paced step's driver call did not return within ``loop.watchdog_s``."""
    STALL = "stall"
    """The loop itself did not run for ``safety.stall_s`` or more and ``safety.on_stall`` is park."""
    UNSUPPORTED = "unsupported"
    """The body refused a request it cannot do (e.g. joint damage on a real robot)."""
    ERROR = "error"
    """Any other error (the log could not be written)."""


class Parked(StrEnum):
    """What became of the park at the end of a run."""

    COMPLETED = "completed"
    ABORTED = "aborted"
    """A second interrupt stopped the park; the legs stayed where they were."""
    FAILED = "failed"
    """The body stopped answering during the park."""
    SKIPPED = "skipped"
    """Nothing to park (a replay, or no command was ever sent)."""


@dataclass(slots=True)
class LoopResult:
    """What happened in one run of the control loop; the run summary is built from this."""

    steps: int = 0
    duration_s: float = 0.0
    wall_s: float = 0.0
    ended: Ended = Ended.DURATION
    parked: Parked = Parked.SKIPPED
    distance_m: float | None = None
    """Straight-line horizontal distance from the start (m); None on a body that does not know it."""
    forward_m: float | None = None
    """Distance along the start heading (m); negative when the robot walked backwards."""
    path_m: float | None = None
    """Length of the trunk's horizontal path (turning on the spot adds little, walking adds a lot)."""
    energy_j: float | None = None
    fell: bool | None = None
    drive: Drive | None = None
    faults: int = 0
    searching_events: dict[str, int] = field(default_factory=dict)
    elevation_events: dict[str, int] = field(default_factory=dict)
    cadence: dict[str, Any] = field(default_factory=dict)
    error: AmosError | None = None
    """Set when the run failed (fault limit, watchdog, driver error); the CLI exits with its code."""
    interrupted: bool = False
    timeline: list[dict[str, Any]] = field(default_factory=list)
    """Each change of gait, MI or terrain: ``{t, gait, mi, terrain}`` (:mod:`amosctl.runtime.timeline`)."""
    segments: list[dict[str, Any]] = field(default_factory=list)
    """One result per mission segment that started (``RunTimeline.segments`` in :mod:`.timeline`)."""
    park_path_m: float | None = None
    """Of ``path_m``, what the park moved the trunk after the walk (m): the segments' paths leave it out."""
    park_energy_j: float | None = None
    """Of ``energy_j``, what the park spent after the walk (J)."""
