"""A tiny test-only body for the loop tests: no physics, deterministic, with scripted faults.

It stands in for a physical robot (which cannot exist in a test): foot contact follows the commanded
CTr joints (a leg whose CTr command is low is on the ground), the trunk advances 1 mm per step, and
faults, stalls and the end of a stream can be scheduled per step.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from amosctl.drivers.base import Driver, DriverFault, DriverInfo, EndOfStream, GroundTruth
from amosctl.robot import CTR, N_LEGS, JointFault, MotorCommand, SensorReading


class ToyBody(Driver):
    def __init__(
        self,
        *,
        realtime: bool = False,
        read_faults: set[int] | None = None,
        stall_at: int | None = None,
        stall_s: float = 0.0,
        end_at: int | None = None,
        power_w: float | None = 10.0,
        current_a: float = 2.0,
        ground_truth: bool = True,
        step_s: float = 0.0372,
        fall_at: int | None = None,
    ) -> None:
        self._info = DriverInfo("toy", step_s, realtime, "test body")
        self.read_faults = read_faults or set()
        self.stall_at, self.stall_s, self.end_at = stall_at, stall_s, end_at
        self.power_w, self.current_a, self.has_gt = power_w, current_a, ground_truth
        self.fall_at = fall_at
        self.reads = 0
        self.writes: list[np.ndarray] = []
        self.faults: list[tuple[int, int, JointFault]] = []
        self.calls: list[str] = []
        self._x = 0.0
        self._last = np.zeros(19)

    @property
    def info(self) -> DriverInfo:
        return self._info

    def open(self) -> None:
        self.calls.append("open")

    def start(self) -> None:
        self.calls.append("start")

    def read(self) -> SensorReading:
        k = self.reads
        self.reads += 1
        if self.end_at is not None and k >= self.end_at:
            raise EndOfStream("end of the toy stream")
        if self.stall_at is not None and k == self.stall_at:
            time.sleep(self.stall_s)
        if k in self.read_faults:
            raise DriverFault(f"toy read fault at read {k}")
        contact = (self._last[CTR] < -0.5).astype(float)
        return SensorReading(
            t=k * self._info.step_s,
            foot_contact=contact,
            ultrasonic=np.zeros(2),
            ir=np.zeros(N_LEGS),
            current_a=self.current_a,
            inclinometer_deg=np.zeros(2),
            light=np.zeros(3),
        )

    def write(self, command: MotorCommand) -> None:
        self._last = command.values.copy()
        self.writes.append(self._last)
        self._x += 0.001

    def stop(self) -> None:
        self.calls.append("stop")

    def close(self) -> None:
        self.calls.append("close")

    def ground_truth(self) -> GroundTruth | None:
        if not self.has_gt:
            return None
        return GroundTruth(
            position_m=np.array([self._x, 0.0, 0.1]),
            yaw_deg=0.0,
            roll_deg=0.0,
            pitch_deg=0.0,
            fell=self.fall_at is not None and len(self.writes) > self.fall_at,
            power_w=float("nan") if self.power_w is None else self.power_w,
        )

    def set_joint_fault(self, motor: int, fault: JointFault) -> None:
        self.faults.append((len(self.writes), motor, fault))


@pytest.fixture
def toy_body() -> type[ToyBody]:
    return ToyBody
