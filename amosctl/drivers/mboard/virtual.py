"""The virtual MBoard: a pseudo-terminal that answers the real byte protocol from a simulated body.

It opens a pty (``os.openpty``); :attr:`VirtualMBoard.path` is the device the driver opens
(``/dev/pts/N``). Each sensor request is answered with a reply encoded from ``body.read()``, each motor
frame is decoded and passed to ``body.write()`` (for the simulator driver: one control step per motor
frame). The encoding is the driver's own table run backwards (:class:`MBoardCodec`), so a run over the
virtual board goes through the real serial code path with the real 8-bit quantisation.

The body is anything with ``read() -> SensorReading`` and ``write(MotorCommand)`` (the driver contract;
``SimDriver`` fits directly); its lifecycle (open/start/close) is the caller's. Faults can be injected
(:class:`FaultPlan`). A pty has no baud-rate pacing: bytes arrive at once; ``wire_time`` makes the board
wait the time the bytes would take on a real 8N1 line before acting on a command and before a reply
is complete.
"""

from __future__ import annotations

import contextlib
import os
import select
import time
import tty
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from pydantic import BaseModel, Field

from amosctl.drivers.base import DriverError, GroundTruth
from amosctl.drivers.mboard.protocol import (
    MOTOR_FRAME_LEN,
    REPLY_LEN,
    REQUEST,
    CommandParser,
    MBoardCodec,
    MotorFrame,
    SensorRequest,
)
from amosctl.drivers.mboard.wiring import MBoardConfig
from amosctl.robot import MotorCommand, SensorReading
from amosctl.tomlconfig import STRICT

BITS_PER_BYTE = 10
"""8N1 framing: start bit, 8 data bits, stop bit."""


class Body(Protocol):
    """What the virtual board needs from a simulated robot: the driver contract's read and write."""

    def read(self) -> SensorReading: ...

    def write(self, command: MotorCommand) -> None: ...


class FaultPlan(BaseModel):
    """Faults the virtual board injects, to exercise the driver's recovery paths. All off by default."""

    model_config = STRICT

    drop_p: float = Field(0.0, ge=0.0, le=1.0, description="Chance that a sensor request gets no reply.")
    garbage_p: float = Field(
        0.0, ge=0.0, le=1.0, description="Chance that 1..40 random bytes precede a reply (resync test)."
    )
    corrupt_p: float = Field(
        0.0, ge=0.0, le=1.0, description="Chance that one data byte of a reply is replaced by a random one."
    )
    delay_s: float = Field(0.0, ge=0.0, le=10.0, description="Extra wait before a reply (s).")
    delay_p: float = Field(1.0, ge=0.0, le=1.0, description="Chance that a reply gets the extra wait.")
    mute_after: int | None = Field(
        None, ge=0, description="Answer this many sensor requests, then stay silent (the port stays open)."
    )
    close_after: int | None = Field(
        None, ge=0, description="Close the port (as if unplugged) after this many motor frames."
    )
    wire_time: bool = Field(False, description="Pace as a real line at the wiring's baud rate (8N1).")
    seed: int = Field(0, ge=0, description="Seed of the fault dice.")


class VirtualMBoard:
    """A pty that behaves as the MBoard for ``body``: :meth:`open`, then :meth:`serve`, then :meth:`close`."""

    def __init__(
        self,
        body: Body,
        config: MBoardConfig,
        faults: FaultPlan | None = None,
        on_reply: Callable[[int, SensorReading, bytes | None], None] | None = None,
    ) -> None:
        """``on_reply(request_index, reading, reply_or_None)`` is called for every request (None: dropped)."""
        self.body = body
        self.config = config
        self.codec = MBoardCodec(config)
        self.faults = faults or FaultPlan()
        self.on_reply = on_reply
        self._rng = np.random.default_rng(self.faults.seed)
        self._parser = CommandParser()
        self._master: int | None = None
        self._slave: int | None = None
        self.path = ""
        self._byte_s = BITS_PER_BYTE / config.baud
        self._rx_free_at = 0.0
        self.closed_by_fault = False
        self.error: str | None = None
        self._start_truth: GroundTruth | None = None
        self.counts = {
            "requests": 0,
            "replies": 0,
            "dropped": 0,
            "garbage": 0,
            "corrupted": 0,
            "delayed": 0,
            "motor_frames": 0,
        }

    def open(self) -> str:
        """Create the pty; return its device path. The board keeps the slave end open too, so the driver
        may close and reopen the port (``mboard-check`` then ``run``) without the board noticing."""
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._start_truth = self._ground_truth()
        return self.path

    def serve(self, should_stop: Callable[[], bool], poll_s: float = 0.05) -> None:
        """Answer commands until ``should_stop()`` is true, a fault closes the port, or the body fails."""
        while self._master is not None and not should_stop():
            ready, _, _ = select.select([self._master], [], [], poll_s)
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                break
            if not data:
                break
            for command in list(self._parser.feed(data)):
                if not self._handle(command):
                    return

    def close(self) -> None:
        """Close both ends of the pty (idempotent)."""
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None

    def summary(self) -> dict[str, Any]:
        """What happened, for the JSON the ``mboard-sim`` command prints on exit."""
        out: dict[str, Any] = {
            "port": self.path,
            "wiring": self.config.wiring,
            **self.counts,
            "bytes_skipped": self._parser.skipped,
            "closed_by_fault": self.closed_by_fault,
            "error": self.error,
        }
        end = self._ground_truth()
        if self._start_truth is not None and end is not None:
            delta = np.asarray(end.position_m) - np.asarray(self._start_truth.position_m)
            out.update(
                start_position_m=[float(v) for v in self._start_truth.position_m],
                end_position_m=[float(v) for v in end.position_m],
                forward_m=float(delta[0]),
                distance_m=float(np.hypot(delta[0], delta[1])),
                fell=bool(end.fell),
            )
        return out

    # ----------------------------------------------------------------- internals

    def _ground_truth(self) -> GroundTruth | None:
        get = getattr(self.body, "ground_truth", None)
        return get() if callable(get) else None

    def _wait_wire(self, n_bytes: int) -> None:
        """With ``wire_time``: act only when a command of ``n_bytes`` would have fully arrived."""
        if not self.faults.wire_time:
            return
        now = time.monotonic()
        self._rx_free_at = max(self._rx_free_at, now) + n_bytes * self._byte_s
        time.sleep(max(0.0, self._rx_free_at - now))

    def _handle(self, command: SensorRequest | MotorFrame) -> bool:
        """Act on one command; False when the board must stop (port closed by a fault, body failed)."""
        try:
            if isinstance(command, MotorFrame):
                self._wait_wire(MOTOR_FRAME_LEN)
                self.body.write(MotorCommand(self.codec.decode_motors(command.frame)))
                self.counts["motor_frames"] += 1
                limit = self.faults.close_after
                if limit is not None and self.counts["motor_frames"] >= limit:
                    self.closed_by_fault = True
                    self.close()
                    return False
                return True
            self._wait_wire(len(REQUEST))
            self._reply(self.body.read())
        except DriverError as exc:
            self.error = exc.message
            self.close()
            return False
        return True

    def _reply(self, reading: SensorReading) -> None:
        f, rng = self.faults, self._rng
        index = self.counts["requests"]
        self.counts["requests"] += 1
        muted = f.mute_after is not None and self.counts["replies"] >= f.mute_after
        if muted or (f.drop_p and rng.random() < f.drop_p):
            self.counts["dropped"] += 1
            if self.on_reply:
                self.on_reply(index, reading, None)
            return
        frame = bytearray(self.codec.encode_reply(reading))
        if f.corrupt_p and rng.random() < f.corrupt_p:
            frame[int(rng.integers(0, REPLY_LEN - 1))] = int(rng.integers(0, 256))
            self.counts["corrupted"] += 1
        prefix = b""
        if f.garbage_p and rng.random() < f.garbage_p:
            prefix = rng.integers(0, 256, size=int(rng.integers(1, 41)), dtype=np.uint8).tobytes()
            self.counts["garbage"] += 1
        if f.delay_s and rng.random() < f.delay_p:
            self.counts["delayed"] += 1
            time.sleep(f.delay_s)
        if f.wire_time:
            time.sleep((len(prefix) + REPLY_LEN) * self._byte_s)
        if self._master is None:
            return
        try:
            os.write(self._master, prefix + bytes(frame))
        except OSError:
            return
        self.counts["replies"] += 1
        if self.on_reply:
            self.on_reply(index, reading, bytes(frame))
