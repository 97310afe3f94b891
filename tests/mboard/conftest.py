"""Fixtures for the MBoard tests: a real pseudo-terminal playing the board by hand, and a small
deterministic stand-in body for the virtual board (the MuJoCo body is used in the end-to-end test)."""

from __future__ import annotations

import contextlib
import math
import os
import select
import threading
import time
import tty
from collections.abc import Iterator

import numpy as np
import pytest

from amosctl.drivers.base import GroundTruth
from amosctl.robot import MotorCommand, SensorReading


class HandBoard:
    """The master end of a pty: the test reads what the driver sent and writes what the board answers."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self._threads: list[threading.Thread] = []

    def read(self, n: int, timeout: float = 2.0) -> bytes:
        """Exactly ``n`` bytes from the driver (fails the test on timeout)."""
        out = bytearray()
        deadline = time.monotonic() + timeout
        while len(out) < n:
            left = deadline - time.monotonic()
            assert left > 0, f"driver sent only {len(out)} of {n} bytes"
            ready, _, _ = select.select([self.master], [], [], left)
            if ready:
                out += os.read(self.master, n - len(out))
        return bytes(out)

    def send(self, data: bytes) -> None:
        os.write(self.master, data)

    def answer(self, *payloads: bytes, delay_s: float = 0.0, gap_s: float = 0.0) -> None:
        """In the background: wait for one sensor request, then send the payloads (with ``gap_s`` between)."""

        def run() -> None:
            with contextlib.suppress(OSError):
                assert self.read(2) == b"\x02\x00"
                time.sleep(delay_s)
                for i, p in enumerate(payloads):
                    if i and gap_s:
                        time.sleep(gap_s)
                    self.send(p)

        t = threading.Thread(target=run, daemon=True)
        t.start()
        self._threads.append(t)

    def join(self) -> None:
        for t in self._threads:
            t.join(timeout=3)
        self._threads.clear()

    def unplug(self) -> None:
        """Close both ends, as when the USB adapter is pulled."""
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def close(self) -> None:
        self.join()
        self.unplug()


@pytest.fixture
def board() -> Iterator[HandBoard]:
    b = HandBoard()
    yield b
    b.close()


class StandInBody:
    """A deterministic toy robot: sensors are smooth functions of the step count and the last command,
    and it moves forward by the TC retraction of the legs whose CTr is down (stance), so a tripod pattern
    in the right phase walks it forward and one in the wrong phase walks it backward."""

    def __init__(self) -> None:
        self.steps = 0
        self.x = 0.0
        self.last = np.zeros(19)
        self.commands: list[np.ndarray] = []

    def read(self) -> SensorReading:
        k = self.steps
        legs = np.arange(6)
        return SensorReading(
            t=k * 0.0372,
            foot_contact=0.5 + 0.5 * np.sin(0.3 * k + legs),
            ultrasonic=np.array([0.5 + 0.4 * math.sin(0.1 * k), 0.3]),
            ir=np.clip(0.2 * (legs / 5.0) + 0.01 * (k % 7), 0.0, 1.0),
            current_a=2.0 + 3.0 * math.sin(0.05 * k),
            inclinometer_deg=np.array([5.0 * math.sin(0.07 * k), -3.0]),
            light=np.array([0.1, 0.5, 0.9]),
        )

    def write(self, command: MotorCommand) -> None:
        values = command.values
        stance = values[6:12] < 0.3
        self.x += float(np.sum(-(values[0:6] - self.last[0:6]) * stance)) * 0.01
        self.last = values.copy()
        self.commands.append(values.copy())
        self.steps += 1

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(np.array([self.x, 0.0, 0.1]), 0.0, 0.0, 0.0, False, 0.0)


@pytest.fixture
def standin_body() -> StandInBody:
    return StandInBody()
