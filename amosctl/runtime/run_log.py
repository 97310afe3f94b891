"""The loop's side of the run log: what it needs from a log writer, and what happens when writing fails.

A log that cannot be written (a full disk) must not stop the robot from parking: the first failure is
remembered, logging stops, and the loop ends the run through its normal park and reports the error.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from amosctl.drivers.base import BodyState
from amosctl.errors import AmosError
from amosctl.robot import MotorCommand, SensorReading


class LogSink(Protocol):
    """What the loop needs from the log writer."""

    def write_step(
        self, step: int, t: float, sensors: SensorReading, command: MotorCommand, snapshot: np.ndarray
    ) -> None: ...

    def write_event(self, t: float, kind: str, data: dict[str, Any] | None = None) -> None: ...

    def write_frame(self, t: float, frame: Any, frame_id: str = "camera") -> None: ...

    def close(self) -> None: ...


class RunLog:
    """Writes to a :class:`LogSink` (or nowhere); after the first failed write, to nowhere."""

    def __init__(self, sink: LogSink | None) -> None:
        self._sink = sink
        self.error: AmosError | None = None
        """The failure that stopped logging, for the loop to end the run with."""

    def event(self, t: float, kind: str, data: dict[str, Any] | None = None) -> None:
        """One event at log time ``t`` (s)."""
        self._write("write_event", t, kind, data or {})

    def step(
        self, step: int, t: float, sensors: SensorReading, command: MotorCommand, snapshot: np.ndarray
    ) -> None:
        """One control step: what was read, what was sent, and the controller's snapshot."""
        self._write("write_step", step, t, sensors, command, snapshot)

    @property
    def wants_body(self) -> bool:
        """True when the sink takes the simulator's body (a writer with ``write_body``), so the loop asks
        the driver for it only then (it costs tens of microseconds a step)."""
        return self._sink is not None and hasattr(self._sink, "write_body")

    def body(self, step: int, t: float, body: BodyState) -> None:
        """The simulator's body at this step: every link's pose, the feet and the joints."""
        self._write("write_body", step, t, body)

    def frame(self, t: float, frame: Any) -> None:
        """One camera frame."""
        self._write("write_frame", t, frame)

    def _write(self, method: str, *args: Any) -> None:
        if self._sink is None:
            return
        try:
            getattr(self._sink, method)(*args)
        except AmosError as exc:
            self._sink = None
            self.error = exc
