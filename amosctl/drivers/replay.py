"""The replay driver: a recorded log as a body.

:meth:`ReplayDriver.read` returns the sensors recorded at each step, in order, through the one hardened
log reader (so a damaged or hostile file is a clear :class:`~amosctl.runtime.log.LogError`, never a
crash). :meth:`ReplayDriver.write` accepts the command the controller computed and compares it with the
command recorded at that step, so a replay measures its own divergence from the original run
(:attr:`ReplayDriver.comparison`). Timing belongs to the loop: ``--rate`` paces it at step_s / rate of
wall time, ``--fast`` runs it as fast as possible (``info.realtime`` is False).

Only the walking part of a log is replayed: the steps before the run's ``park`` event, whose motor
commands came from the controller. Steps a run logged after a fault are replayed as recorded.
``start_offset_s`` skips the first seconds of log time; ``loop`` starts again from there at the end;
``camera`` attaches the recorded camera frames again (for a terrain classifier in the loop).

Only a replay that starts at the log's first step, on a fresh controller, can be compared with the
recording: the controller's state (CPG, delay lines, forward models, filters) at a later step is not in
the log, so a replay started mid-log computes other commands however correct it is, and a looping
replay's second pass starts from the state the first pass ended in. The driver therefore compares the
first pass of a replay from the first step and nothing else (:attr:`ReplayDriver.comparable`,
:attr:`ReplayDriver.comparison_note`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amosctl.drivers.base import Driver, DriverError, DriverInfo, EndOfStream
from amosctl.robot import DEFAULT_STEP_S, MotorCommand, SensorReading


@dataclass(slots=True)
class Comparison:
    """Recorded vs recomputed motor commands over the steps compared so far."""

    steps: int = 0
    """Steps compared (the first pass of a replay from the log's first step; see the module docstring)."""
    max_abs_diff: float = 0.0
    first_divergent_step: int | None = None
    """Recorded index of the first step whose commands differ by more than the tolerance."""
    max_diff_step: int | None = None
    max_diff_motor: int | None = None

    def as_dict(self) -> dict[str, float | int | None]:
        return {
            "steps": self.steps,
            "max_abs_diff": self.max_abs_diff,
            "first_divergent_step": self.first_divergent_step,
            "max_diff_step": self.max_diff_step,
            "max_diff_motor": self.max_diff_motor,
        }


class ReplayDriver(Driver):
    """Feeds a recorded log back as sensor readings (see the module docstring)."""

    def __init__(
        self,
        path: str | Path,
        *,
        start_offset_s: float = 0.0,
        loop: bool = False,
        tolerance: float = 0.0,
        camera: bool = False,
    ) -> None:
        if not (math.isfinite(start_offset_s) and start_offset_s >= 0):
            raise DriverError(f"start offset must be a number of seconds >= 0, got {start_offset_s!r}")
        self.path = Path(path)
        self.start_offset_s = float(start_offset_s)
        self.loop = loop
        self.tolerance = tolerance
        self.camera = camera
        """Attach the recorded camera frames to the readings (decoded; off when only commands matter)."""
        self.comparison = Comparison()
        self.current_step: int | None = None
        """Recorded step index of the reading last returned."""
        self.run_metadata: dict[str, str] = {}
        self.park_step: int | None = None
        self.drive_events: list[tuple[int, dict]] = []
        """(recorded step, drive data) of every ``drive`` event, in order."""
        self._reader = None
        self._steps: Iterator | None = None
        self._recorded: np.ndarray | None = None
        self._t0 = 0.0
        self._step_s = DEFAULT_STEP_S
        self._started = False
        self.passes = 0
        """Times a looping replay went back to its start."""
        self.replayed_steps = 0
        """Readings returned so far, over every pass."""
        self.log_first_step: int | None = None
        """Recorded index of the log's first step."""
        self.start_step: int | None = None
        """Recorded index of the first step replayed (later than :attr:`log_first_step` after an offset)."""

    @property
    def info(self) -> DriverInfo:
        return DriverInfo(
            name="replay", step_s=self._step_s, realtime=False, description=f"log {self.path.name}"
        )

    def open(self) -> None:
        from amosctl.runtime.log import open_log

        if self._reader is not None:
            return
        reader = open_log(self.path)
        self.run_metadata = dict(reader.run)
        step_s = self.run_metadata.get("step_s")
        try:
            if step_s is not None:
                self._step_s = float(step_s)
        except ValueError:
            raise DriverError(f"{self.path}: metadata step_s {step_s!r} is not a number") from None
        self.park_step = reader.park_step()
        for event in reader.events():
            step = event.data.get("step")
            if event.kind == "drive" and isinstance(step, int):
                self.drive_events.append((step, event.data))
        self._reader = reader

    def _iterate(self) -> Iterator:
        assert self._reader is not None
        first = True
        frames = self._reader.frames() if self.camera else iter(())
        frame = next(frames, None)
        for rec in self._reader.steps(snapshot=False):
            # a frame is logged with its step's log time; attach it to that step's reading
            while frame is not None and frame.t < rec.t - 1e-9:
                frame = next(frames, None)
            if frame is not None and abs(frame.t - rec.t) <= 1e-9:
                rec.sensors.camera = frame.decode()
                frame = next(frames, None)
            if first:
                self._t0 = rec.t
                self.log_first_step = rec.step
                first = False
            if self.park_step is not None and rec.step >= self.park_step:
                return
            if rec.t - self._t0 < self.start_offset_s - 1e-9:
                continue
            if self.start_step is None:
                self.start_step = rec.step
            yield rec

    @property
    def comparable(self) -> bool:
        """True when the replay started at the log's first step: only then can the recomputed commands
        equal the recorded ones (see the module docstring). True before the first read."""
        return self.start_step is None or self.start_step == self.log_first_step

    @property
    def comparison_note(self) -> str | None:
        """Why the commands were not compared, or which part was; None for a whole single pass."""
        if not self.comparable:
            return (
                f"started mid-log (at recorded step {self.start_step}, --start-offset "
                f"{self.start_offset_s:g} s): the controller's state at that step is not in the log, so "
                "its commands cannot match the recorded ones; replay from the start to compare"
            )
        if self.passes > 0:
            return (
                f"compared the first pass only ({self.comparison.steps} steps): each later pass starts "
                "from the controller state the previous pass ended in"
            )
        return None

    def _comparing(self) -> bool:
        """Whether the step just read is one a comparison means something for."""
        return self.comparable and self.passes == 0

    def start(self) -> None:
        if self._reader is None:
            self.open()
        self._steps = self._iterate()
        self._started = True

    def read(self) -> SensorReading:
        if not self._started or self._steps is None:
            raise DriverError("replay driver: read() before start()")
        rec = next(self._steps, None)
        if rec is None and self.loop:
            self.passes += 1
            self._steps = self._iterate()
            rec = next(self._steps, None)
        if rec is None:
            self._recorded = None
            raise EndOfStream(f"end of log {self.path.name}")
        self.current_step = rec.step
        self.replayed_steps += 1
        self._recorded = rec.command.values if self._comparing() else None
        return rec.sensors

    def write(self, command: MotorCommand) -> None:
        recorded = self._recorded
        if recorded is None:
            return
        diff = np.abs(np.asarray(command.values, dtype=float) - recorded)
        worst = int(np.argmax(diff))
        value = float(diff[worst])
        c = self.comparison
        c.steps += 1
        if value > c.max_abs_diff:
            c.max_abs_diff, c.max_diff_step, c.max_diff_motor = value, self.current_step, worst
        if value > self.tolerance and c.first_divergent_step is None:
            c.first_divergent_step = self.current_step
        self._recorded = None

    def stop(self) -> None:
        self._started = False

    def close(self) -> None:
        self._started = False
        self._steps = None
