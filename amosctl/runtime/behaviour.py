"""The one place that decides what the controller is asked to do: its MI (gait), its body lift, its
direction inputs, and the reflex and backbone switches.

Four sources may have a say, in this order of precedence:

1. the command line (``--mi X`` or ``--gait NAME|auto``), for the whole run;
2. the running mission segment (its gait, direction, reflex and backbone switches, each optional);
3. the terrain class (when the gait is ``auto``), through the profile's ``[terrain_gaits]``;
4. the profile's ``[walk]`` section, and failing that the controller configuration as it is.

The body lift follows the ground: the terrain class when the gait is ``auto``, else the running (or last)
mission segment's ``terrain``, else the profile's ``[walk] terrain``, each through the profile's
``[terrain_lift]``; failing all, ``controller.mapping.body_lift_deg``. The original code kept the lift per
terrain in a table as well (docs/controller-choices.md#body-lift). A lift goes up as soon as the ground
changes but comes down only after the body has walked ``[walk] lift_lower_after_m`` since (when the body
reports a position): the camera labels a ground before the trunk reaches it, a mission switches where the
trunk is, and either way the hind legs are still in the loose or rough ground the belly would sink into.

:class:`BehaviourSelector` turns them into one :class:`Drive` per step and says when it changed, with
the events to log (``gait_switch``, ``body_lift``, ``direction``, ``segment``). The loop applies a changed
drive to the controller through :func:`apply_drive` and logs a ``drive`` event, so a replay can re-apply
exactly the same inputs at the same steps (the lift's ramp is the controller's, so it replays too).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any, Protocol

import numpy as np

from amosctl.errors import ConfigError
from amosctl.profile import Profile
from amosctl.runtime.controller.config import DIRECTIONS, MI_RANGE_TEXT, mi_in_range
from amosctl.runtime.mission import MissionProgress, Segment


@dataclass(frozen=True, slots=True)
class Drive:
    """What the controller is asked to do from this step on."""

    gait: str
    """Gait name, or ``mi=<value>`` for an MI that has no name."""
    mi: float
    direction: str
    """A key of :data:`~amosctl.runtime.controller.config.DIRECTIONS`, or ``custom`` (profile inputs)."""
    searching: bool
    """Foothold searching (local leg control) on."""
    elevation: bool
    """Leg elevation (local leg control) on."""
    backbone: bool
    """Reactive backbone-joint control on."""
    obstacle: bool
    """Ultrasonic obstacle avoidance (turning MRC) on."""
    auto: bool = False
    """The gait follows the terrain class."""
    terrain: str | None = None
    """The terrain class the gait was chosen for (auto only)."""
    body_lift_deg: float | None = None
    """Body lift asked of the controller (deg; it ramps there); None (a log from before the lift was an
    input) leaves the controller's configured lift alone."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict[str, Any]) -> Drive:
        """Rebuild from :meth:`as_dict` output (a log's ``drive`` event); raises KeyError/TypeError."""
        return Drive(
            gait=str(data["gait"]),
            mi=float(data["mi"]),
            direction=str(data["direction"]),
            searching=bool(data["searching"]),
            elevation=bool(data["elevation"]),
            backbone=bool(data["backbone"]),
            obstacle=bool(data["obstacle"]),
            auto=bool(data.get("auto", False)),
            terrain=None if data.get("terrain") is None else str(data["terrain"]),
            body_lift_deg=None if data.get("body_lift_deg") is None else float(data["body_lift_deg"]),
        )


@dataclass(frozen=True, slots=True)
class BehaviourEvent:
    kind: str
    data: dict[str, Any]


class BehaviourSource(Protocol):
    """What the loop asks each step: the drive now, and what changed (live selector or a recording)."""

    mission: MissionProgress | None
    current: Drive | None

    def update(
        self, t: float, position: np.ndarray | None, terrain: str | None = None
    ) -> tuple[Drive, list[BehaviourEvent]]: ...


class DriveTarget(Protocol):
    """What :func:`apply_drive` needs from a controller."""

    def set_mi(self, mi: float) -> None: ...

    def set_direction(self, direction: str) -> None: ...

    def set_switches(self, **switches: bool) -> None: ...

    def set_body_lift(self, deg: float) -> None: ...


def apply_drive(controller: DriveTarget, drive: Drive) -> None:
    """Set the controller's MI, body lift, direction inputs and switches from ``drive``."""
    controller.set_mi(drive.mi)
    if drive.body_lift_deg is not None:
        controller.set_body_lift(drive.body_lift_deg)
    if drive.direction != "custom":
        controller.set_direction(drive.direction)
    controller.set_switches(
        searching=drive.searching, elevation=drive.elevation, backbone=drive.backbone, obstacle=drive.obstacle
    )


def _direction_of_inputs(profile: Profile) -> str:
    d = profile.controller.drive
    inputs = (d.i1, d.i2, d.i3, d.i4)
    for name, values in DIRECTIONS.items():
        if values == inputs:
            return name
    return "custom"


def check_gait_choice(gait: str | None, mi: float | None) -> None:
    """The one rule for a run's gait request: ``--gait NAME|auto`` or ``--mi X``, not both, and MI within
    range. Raises ConfigError (exit 2) before anything starts."""
    if gait is not None and mi is not None:
        raise ConfigError("give either --gait or --mi, not both", field="--gait/--mi")
    if mi is not None and not mi_in_range(mi):
        raise ConfigError(f"MI {mi} out of range", field="--mi", allowed=MI_RANGE_TEXT)


class BehaviourSelector:
    """Combines command line, mission, terrain class and profile into one :class:`Drive` per step."""

    def __init__(
        self,
        profile: Profile,
        *,
        gait: str | None = None,
        mi: float | None = None,
        mission: MissionProgress | None = None,
    ) -> None:
        check_gait_choice(gait, mi)
        self.profile = profile
        self.mission = mission
        self._cli_gait = gait
        self._cli_mi = mi
        if gait is not None and gait != "auto":
            profile.gait_mi(gait)  # raises ConfigError naming the known gaits
        if mission is not None:
            self._check_mission_gaits(mission)
        ctl = profile.controller
        self._base = Drive(
            gait="",
            mi=ctl.cpg.mi,
            direction=profile.walk.direction or _direction_of_inputs(profile),
            searching=ctl.local_leg.searching,
            elevation=ctl.local_leg.elevation,
            backbone=ctl.backbone.enabled,
            obstacle=ctl.obstacle.enabled,
        )
        self._base = replace(self._base, gait=profile.gait_name(ctl.cpg.mi) or f"mi={ctl.cpg.mi:g}")
        self._mission_gait: str | float | None = None
        self._mission_terrain: str | None = None
        self._lowering_from: np.ndarray | None = None
        """Where the body was when ``auto`` first asked for a lower lift than the one in force."""
        self._lift_ground: str | None = None
        self.current: Drive | None = None

    def _check_mission_gaits(self, progress: MissionProgress) -> None:
        for i, seg in enumerate(progress.mission.segment):
            if seg.terrain is not None and seg.terrain not in self.profile.terrain_lift:
                raise ConfigError(
                    f"unknown terrain class {seg.terrain!r}",
                    file=progress.source or None,
                    field=f"segment.{i}.terrain",
                    allowed=", ".join(sorted(self.profile.terrain_lift)),
                )
            if isinstance(seg.gait, str) and seg.gait != "auto" and seg.gait not in self.profile.gaits:
                raise ConfigError(
                    f"unknown gait {seg.gait!r}",
                    file=progress.source or None,
                    field=f"segment.{i}.gait",
                    allowed=", ".join(sorted(self.profile.gaits)) + ", auto, or an MI number",
                )

    def _gait_choice(self, segment: Segment | None) -> str | float | None:
        if self._cli_mi is not None:
            return float(self._cli_mi)
        if self._cli_gait is not None:
            return self._cli_gait
        if segment is not None and segment.gait is not None:
            return segment.gait
        if self._mission_gait is not None:
            return self._mission_gait
        return self.profile.walk.gait

    def _resolve(self, choice: str | float | None, terrain: str | None, previous: Drive | None) -> Drive:
        base = self._base
        if choice is None:
            return base
        if isinstance(choice, float | int):
            mi = float(choice)
            return replace(base, gait=self.profile.gait_name(mi) or f"mi={mi:g}", mi=mi)
        if choice == "auto":
            table = self.profile.terrain_gaits
            label = terrain if terrain in table else None  # no (or an unmapped) label: keep the gait
            if label is None and previous is not None and previous.auto:
                return replace(base, gait=previous.gait, mi=previous.mi, auto=True, terrain=previous.terrain)
            # before the first label: the hard-ground gait (the robot starts on the floor it stands on)
            name = table.get(label or "hard") or next(iter(table.values()))
            return replace(base, gait=name, mi=self.profile.gaits[name], auto=True, terrain=label)
        return replace(base, gait=choice, mi=self.profile.gaits[choice])

    def _lift(self, drive: Drive) -> tuple[float, str | None]:
        """The body lift for ``drive`` and the terrain class it was taken for (None: the configured one)."""
        table = self.profile.terrain_lift
        # auto, before the first label: the floor it stands on, as for the gait
        known = self._mission_terrain or self.profile.walk.terrain
        ground = (drive.terrain or "hard") if drive.auto else known
        if ground is not None and ground in table:
            return float(table[ground]), ground
        return float(self.profile.controller.mapping.body_lift_deg), None

    def _hold_high(self, drive: Drive, lift: float, position: np.ndarray | None) -> bool:
        """A lower lift is asked for: keep the one in force until the body has walked
        ``walk.lift_lower_after_m`` since the lower lift was first asked for (no position: lower now)."""
        previous = self.current
        if previous is None or previous.body_lift_deg is None or position is None:
            self._lowering_from = None
            return False
        if lift >= previous.body_lift_deg:
            self._lowering_from = None
            return False
        if self._lowering_from is None:
            self._lowering_from = np.array(position[:2], dtype=float)
        walked = float(np.hypot(*(np.asarray(position[:2], dtype=float) - self._lowering_from)))
        if walked < self.profile.walk.lift_lower_after_m:
            return True
        self._lowering_from = None
        return False

    def update(
        self, t: float, position: np.ndarray | None, terrain: str | None = None
    ) -> tuple[Drive, list[BehaviourEvent]]:
        """The drive for the step at body time ``t``, and what changed (empty list if nothing)."""
        events: list[BehaviourEvent] = []
        segment: Segment | None = None
        if self.mission is not None:
            first = self.current is None
            if first:
                self.mission.start(t, position)
            changed = self.mission.update(t, position)
            segment = self.mission.segment
            if (first or changed) and segment is not None:
                events.append(
                    BehaviourEvent(
                        "segment",
                        {"index": self.mission.index, "name": segment.name, "t": t},
                    )
                )
            if segment is not None and segment.gait is not None:
                self._mission_gait = segment.gait
            if segment is not None and segment.terrain is not None:
                self._mission_terrain = segment.terrain
        drive = self._resolve(self._gait_choice(segment), terrain, self.current)
        lift, lift_ground = self._lift(drive)
        if self._hold_high(drive, lift, position):
            assert self.current is not None and self.current.body_lift_deg is not None
            lift, lift_ground = self.current.body_lift_deg, self._lift_ground
        self._lift_ground = lift_ground
        drive = replace(drive, body_lift_deg=lift)
        if segment is not None:
            drive = replace(
                drive,
                direction=segment.direction,
                searching=drive.searching if segment.reflexes is None else segment.reflexes,
                elevation=drive.elevation if segment.reflexes is None else segment.reflexes,
                backbone=drive.backbone if segment.backbone is None else segment.backbone,
                obstacle=drive.obstacle if segment.obstacle is None else segment.obstacle,
            )
        elif self.mission is not None and self.mission.finished:
            drive = replace(drive, direction="stop")
        previous = self.current
        if previous is None or drive.gait != previous.gait or drive.mi != previous.mi:
            events.append(
                BehaviourEvent(
                    "gait_switch",
                    {
                        "from": None if previous is None else previous.gait,
                        "to": drive.gait,
                        "mi_from": None if previous is None else previous.mi,
                        "mi_to": drive.mi,
                        "terrain": drive.terrain,
                    },
                )
            )
        if previous is None or drive.body_lift_deg != previous.body_lift_deg:
            events.append(
                BehaviourEvent(
                    "body_lift",
                    {
                        "from": None if previous is None else previous.body_lift_deg,
                        "to": drive.body_lift_deg,
                        "terrain": lift_ground,
                    },
                )
            )
        if previous is not None and drive.direction != previous.direction:
            events.append(BehaviourEvent("direction", {"from": previous.direction, "to": drive.direction}))
        self.current = drive
        if previous is None or drive != previous:
            events.append(BehaviourEvent("drive", drive.as_dict()))
        return drive, events


class RecordedBehaviour:
    """Re-applies the drives a log recorded, each from its recorded step on (replay).

    ``current_step`` returns the recorded index of the step being replayed; the drive in force is the
    last one logged at or before it.
    """

    mission: MissionProgress | None = None

    def __init__(
        self, drives: list[tuple[int, dict[str, Any]]], current_step: Callable[[], int | None]
    ) -> None:
        self._drives = sorted(((s, Drive.from_dict(d)) for s, d in drives), key=lambda x: x[0])
        self._current_step = current_step
        self.current: Drive | None = None

    def update(
        self, t: float, position: np.ndarray | None, terrain: str | None = None
    ) -> tuple[Drive, list[BehaviourEvent]]:
        step = self._current_step() or 0
        drive = self.current
        for s, d in self._drives:
            if s > step:
                break
            drive = d
        if drive is None:
            raise ConfigError(
                "the log has no 'drive' event at or before its first step; cannot replay its inputs"
            )
        events = [] if drive == self.current else [BehaviourEvent("drive", drive.as_dict())]
        self.current = drive
        return drive, events
