"""Missions: an ordered list of walking segments and the criteria that say whether the run succeeded.

A mission file (``missions/*.toml``)::

    description = "..."
    profile = "climb"               # optional; --profile overrides (default flat)
    world = "terrain-course"        # simulator only; --world overrides
    damage = ["R1.FTi=limp@10"]     # optional joint damage, same syntax as --damage

    [[segment]]
    name = "warm-up"
    direction = "forward"           # forward | backward | left | right | stop
    gait = "tetrapod"               # a gait name, an MI number, or "auto" (terrain class)
    duration_s = 10                 # exactly one of duration_s, distance_m, until_s
    reflexes = true                 # optional; unset keeps the profile's switch
    backbone = false                # optional; unset keeps the profile's switch
    obstacle = true                 # optional: ultrasonic obstacle avoidance
    terrain = "loose"               # optional: the ground walked; the body lift from [terrain_lift]

    [success]
    min_distance_m = 1.0
    not_fallen = true

``duration_s`` ends the segment after that much body time, ``distance_m`` once the body has moved that far
(horizontally, from where the segment began; needs a body that knows its position, i.e. the simulator),
``until_s`` at that mission time. A distance segment also ends after ``max_duration_s`` so a stuck robot
cannot hang a run; the ``completed`` criterion then fails.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, Field, field_validator, model_validator

from amosctl import paths
from amosctl.errors import ConfigError
from amosctl.profile import GAIT_NAME, Direction
from amosctl.robot import JointFault, parse_joint
from amosctl.runtime.controller.config import MI_RANGE_TEXT, mi_in_range
from amosctl.runtime.energy import energy_per_metre
from amosctl.tomlconfig import STRICT, load_model

if TYPE_CHECKING:
    from amosctl.runtime.outcome import LoopResult

GaitChoice = str | float
"""A gait name from the profile, an MI value, or ``"auto"``."""


class Segment(BaseModel):
    """One part of a mission: walk this way, with this gait, until this end condition."""

    model_config = STRICT

    name: str = Field("", description="Label shown in the live panel and the log.")
    direction: Direction = Field("forward", description="Walking direction.")
    gait: GaitChoice | None = Field(
        None, description=f"Gait name, MI ({MI_RANGE_TEXT}) or 'auto'; unset keeps the current gait."
    )
    duration_s: float | None = Field(None, gt=0.0, le=86_400.0, description="Segment length, body time (s).")
    distance_m: float | None = Field(
        None, gt=0.0, le=10_000.0, description="End once this far from the segment's start (m)."
    )
    until_s: float | None = Field(None, gt=0.0, le=86_400.0, description="End at this mission time (s).")
    max_duration_s: float = Field(
        120.0, gt=0.0, le=86_400.0, description="A distance segment gives up after this long (s)."
    )
    reflexes: bool | None = Field(None, description="Local leg reflexes (searching, elevation) on/off.")
    backbone: bool | None = Field(None, description="Reactive backbone-joint control on/off.")
    obstacle: bool | None = Field(None, description="Ultrasonic obstacle avoidance (turning MRC) on/off.")
    terrain: str | None = Field(
        None,
        description=(
            "The ground this segment walks on, a class of the profile's [terrain_lift]: sets the body "
            "lift (a gait 'auto' follows the camera's class instead); unset keeps the current lift."
        ),
    )

    @field_validator("gait")
    @classmethod
    def _gait(cls, value: GaitChoice | None) -> GaitChoice | None:
        if isinstance(value, bool):
            raise ValueError("must be a gait name, an MI number or 'auto'")
        if isinstance(value, float | int) and not mi_in_range(float(value)):
            raise ValueError(f"MI must be within {MI_RANGE_TEXT}, got {value}")
        if isinstance(value, str) and value != "auto" and not GAIT_NAME.match(value):
            raise ValueError(f"gait must be a gait name (snake_case), an MI number or 'auto', got {value!r}")
        return value

    @model_validator(mode="after")
    def _one_end(self) -> Segment:
        ends = [e for e in (self.duration_s, self.distance_m, self.until_s) if e is not None]
        if len(ends) != 1:
            raise ValueError("a segment needs exactly one of duration_s, distance_m, until_s")
        return self


@dataclass(frozen=True, slots=True)
class CriterionResult:
    """One mission success criterion: its name, the target, the value reached and whether it passed."""

    name: str
    target: float | bool | None
    value: float | bool | None
    passed: bool

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "target": self.target, "value": self.value, "passed": self.passed}


class SuccessCriteria(BaseModel):
    """What a successful run must achieve; each criterion set is checked and reported."""

    model_config = STRICT

    min_distance_m: float | None = Field(None, ge=0.0, description="Total horizontal distance at least (m).")
    min_forward_m: float | None = Field(
        None, description="Displacement along the start heading at least (m); negative for backward missions."
    )
    min_path_m: float | None = Field(
        None, ge=0.0, description="Length of the path walked at least (m); turning on the spot adds little."
    )
    not_fallen: bool = Field(True, description="The body must not fall or flip.")
    completed: bool = Field(True, description="Every segment must end by its own end condition.")
    max_energy_per_m_j: float | None = Field(None, gt=0.0, description="Energy per metre at most (J/m).")

    def judge(self, outcome: LoopResult, completed: bool) -> list[CriterionResult]:
        """Each criterion that is set, checked against a run's outcome. ``completed``: every segment ended
        by its own condition (see :attr:`MissionProgress.completed`)."""
        out: list[CriterionResult] = []
        d, fwd, path = outcome.distance_m, outcome.forward_m, outcome.path_m
        if self.min_distance_m is not None:
            target = self.min_distance_m
            out.append(CriterionResult("min_distance_m", target, d, d is not None and d >= target))
        if self.min_path_m is not None:
            target = self.min_path_m
            out.append(CriterionResult("min_path_m", target, path, path is not None and path >= target))
        if self.min_forward_m is not None:
            target = self.min_forward_m
            ok = fwd is not None and (fwd >= target if target >= 0 else fwd <= target)
            out.append(CriterionResult("min_forward_m", target, fwd, ok))
        if self.not_fallen:
            upright = None if outcome.fell is None else not outcome.fell
            out.append(CriterionResult("not_fallen", True, upright, outcome.fell is False))
        if self.completed:
            done = completed and not outcome.interrupted and outcome.error is None
            out.append(CriterionResult("completed", True, done, done))
        if self.max_energy_per_m_j is not None:
            target = self.max_energy_per_m_j
            epm = energy_per_metre(outcome.energy_j, d)
            out.append(CriterionResult("max_energy_per_m_j", target, epm, epm is not None and epm <= target))
        return out


class Mission(BaseModel):
    """A mission file (see the module docstring)."""

    model_config = STRICT

    description: str = Field("", description="What the mission demonstrates.")
    profile: str | None = Field(None, description="Profile (name or path) to run with; --profile overrides.")
    world: str | None = Field(None, description="Simulator world (name or path); --world overrides.")
    damage: list[str] = Field(
        default_factory=list, description="Joint damage, each JOINT=limp|locked[@S] as for --damage."
    )
    segment: list[Segment] = Field(min_length=1, description="The segments, run in order.")
    success: SuccessCriteria = Field(default_factory=SuccessCriteria)

    @field_validator("damage")
    @classmethod
    def _damage(cls, specs: list[str]) -> list[str]:
        for spec in specs:
            try:
                parse_damage(spec)
            except ConfigError as exc:
                raise ValueError(exc.message) from None
        return specs


class DamageSpec(BaseModel):
    """One parsed ``JOINT=limp|locked[@S]``."""

    model_config = STRICT

    motor: int = Field(ge=0, le=18)
    fault: JointFault
    at_s: float = Field(0.0, ge=0.0)
    text: str = ""


def parse_damage(spec: str) -> DamageSpec:
    """Parse ``R1.FTi=limp@5`` (joint, fault, optional start time in body seconds)."""
    allowed = "JOINT=limp|locked[@SECONDS], e.g. R1.FTi=limp or CR0=locked@5"
    joint, sep, rest = spec.partition("=")
    if not sep:
        raise ConfigError(f"damage {spec!r}: missing '='", field="damage", allowed=allowed)
    fault_text, at, when = rest.partition("@")
    try:
        motor = parse_joint(joint)
    except ConfigError as exc:
        raise ConfigError(
            f"damage {spec!r}: unknown joint {joint.strip()!r}", field="damage", allowed=exc.allowed
        ) from None
    fault_text = fault_text.strip().lower()
    if fault_text not in (JointFault.LIMP, JointFault.LOCKED):
        raise ConfigError(f"damage {spec!r}: unknown fault {fault_text!r}", field="damage", allowed=allowed)
    at_s = 0.0
    if at:
        try:
            at_s = float(when)
        except ValueError:
            raise ConfigError(
                f"damage {spec!r}: bad time {when!r}", field="damage", allowed=allowed
            ) from None
        if not at_s >= 0.0 or at_s == float("inf"):
            raise ConfigError(f"damage {spec!r}: time must be >= 0 s", field="damage", allowed=allowed)
    return DamageSpec(motor=motor, fault=JointFault(fault_text), at_s=at_s, text=spec)


def load_mission(name_or_path: str | Path) -> tuple[Mission, Path]:
    """Resolve and validate a mission file; errors name the file, the key and the allowed range."""
    path = paths.resolve("missions", name_or_path)
    return load_model(Mission, path), path


class MissionProgress:
    """Tracks which segment is running and why each one ended.

    :meth:`update` is called once per step with the mission time and the body position (None where the
    body does not know it); it moves to the next segment when the current one's end condition holds.
    """

    def __init__(self, mission: Mission, source: str = "") -> None:
        self.mission = mission
        self.source = source
        self.index = 0
        self.ended_by: list[str] = []
        """Per finished segment: duration, distance, until, or max_duration (gave up)."""
        self._start_t = 0.0
        self._start_pos: np.ndarray | None = None

    @property
    def needs_position(self) -> bool:
        return any(s.distance_m is not None for s in self.mission.segment)

    @property
    def finished(self) -> bool:
        return self.index >= len(self.mission.segment)

    @property
    def segment(self) -> Segment | None:
        return None if self.finished else self.mission.segment[self.index]

    @property
    def completed(self) -> bool:
        """Every segment ended by its own condition (none gave up, none left unfinished)."""
        return self.finished and "max_duration" not in self.ended_by

    def start(self, t: float, position: np.ndarray | None) -> None:
        self.index = 0
        self.ended_by = []
        self._start_t = t
        self._start_pos = None if position is None else np.array(position, dtype=float)

    def update(self, t: float, position: np.ndarray | None) -> bool:
        """Advance past every segment whose end condition holds at ``t``; True if the segment changed."""
        changed = False
        while not self.finished:
            reason = self._end_reason(self.mission.segment[self.index], t, position)
            if reason is None:
                break
            self.ended_by.append(reason)
            self.index += 1
            self._start_t = t
            self._start_pos = None if position is None else np.array(position, dtype=float)
            changed = True
        return changed

    def _end_reason(self, seg: Segment, t: float, position: np.ndarray | None) -> str | None:
        elapsed = t - self._start_t
        eps = 1e-9
        if seg.duration_s is not None:
            return "duration" if elapsed >= seg.duration_s - eps else None
        if seg.until_s is not None:
            return "until" if t >= seg.until_s - eps else None
        if position is not None and self._start_pos is not None:
            moved = float(np.hypot(*(np.asarray(position)[:2] - self._start_pos[:2])))
            if seg.distance_m is not None and moved >= seg.distance_m:
                return "distance"
        return "max_duration" if elapsed >= seg.max_duration_s - eps else None
