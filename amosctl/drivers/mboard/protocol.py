"""The MBoard byte protocol, pure: frames, the wiring's scalings in both directions, and the two
stream decoders (replies on the driver's side, commands on the board's side). No I/O, no clocks.

Frames (original ``amosIIserialv2.cpp``; docs/mboard.md#frames):

* sensor request: ``0x02 0x00`` (the original wrote a 100-byte buffer; only these two bytes mean anything);
* sensor reply: 32 unsigned bytes (channels 1..32) followed by the sync byte ``0x00``, no checksum;
* motor frame: ``0x01``, 32 servo bytes (channels 1..32), ``0x00``.

Motor values map to bytes with the original integer truncation, ``int((m+1)/2*(at_plus-at_minus)+at_minus)``,
after the CTr offset and clipping. The inverse (for the virtual board) reads a byte as the centre of the
interval of m that truncates to it, then removes the CTr offset; so it recovers the command to within
half a byte step (about 0.004 in m), except where the offset's clipping lost the value (CTr commands
below -0.9 all reach the wire as -1).

Sensor bytes scale with :mod:`~amosctl.drivers.mboard.wiring`. Conventions of the decoded reading:
a sensor that is not wired, or an inclinometer that is not installed, is NaN; a raw byte outside the
wiring's plausible range (or an inclinometer byte outside the arcsine's domain, or a current beyond the
sensor's rated range) is NaN *and* flagged. Every other value is finite. Joint angles are None (the board
does not report them).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from amosctl.drivers.base import DriverFault
from amosctl.drivers.mboard.channels import LINEAR_GROUPS, SENSOR_CHANNELS, SensorChannel
from amosctl.drivers.mboard.wiring import N_CHANNELS, LinearSensor, MBoardConfig
from amosctl.robot import CTR, MOTOR_NAMES, N_MOTORS, SensorReading

REQUEST = bytes([0x02, 0x00])
"""The sensor request ("get sensors")."""
MOTOR_HEADER = 0x01
"""First byte of a motor frame ("set motors")."""
SYNC = 0x00
"""Last byte of a sensor reply and of a motor frame."""
REPLY_LEN = N_CHANNELS + 1
"""A sensor reply: 32 data bytes and the sync byte."""
MOTOR_FRAME_LEN = N_CHANNELS + 2
"""A motor frame: header, 32 servo bytes, terminator."""
IDLE_BYTE = 128
"""Servo byte of a channel no motor uses (the original's start value), and filler for unwired sensors."""
MAX_BUFFER = 4096
"""Bytes a stream decoder keeps; older bytes are discarded (a flood of garbage cannot grow memory)."""


class FrameError(DriverFault):
    """A byte string is not a valid frame (wrong length, wrong header or sync byte)."""


@dataclass(frozen=True, slots=True)
class DecodedReply:
    """One sensor reply: the raw bytes, the scaled reading, and the channels flagged as implausible."""

    raw: np.ndarray
    """(32,) uint8, channel c at index c - 1."""
    reading: SensorReading
    out_of_range: tuple[str, ...] = ()
    """Names (``foot_contact.R1``, ``current``, ``inclinometer.roll``) read as NaN because implausible."""


@dataclass(frozen=True, slots=True)
class _Linear:
    name: str
    index: int  # 0-based byte index, -1 = not wired
    raw_at_0: float
    raw_at_1: float
    valid_min: int
    valid_max: int


def _linear(channel: SensorChannel, config: MBoardConfig) -> _Linear:
    spec = channel.spec(config.sensors)
    assert isinstance(spec, LinearSensor)
    index = spec.channel - 1 if spec.channel is not None else -1
    return _Linear(channel.name, index, spec.raw_at_0, spec.raw_at_1, spec.valid_min, spec.valid_max)


class MBoardCodec:
    """The wiring compiled into arrays: motor values <-> servo bytes, raw reply bytes <-> SensorReading.

    One table, two directions: the driver uses :meth:`encode_motors` and :meth:`decode_reply`, the
    virtual board :meth:`decode_motors` and :meth:`encode_reply`.
    """

    def __init__(self, config: MBoardConfig) -> None:
        self.config = config
        motors = [config.motors[name] for name in MOTOR_NAMES]
        self._motor_index = np.array([m.channel - 1 for m in motors])
        self._at_minus = np.array([float(m.at_minus) for m in motors])
        self._at_plus = np.array([float(m.at_plus) for m in motors])
        self._offset = np.zeros(N_MOTORS)
        self._offset[CTR] = config.ctr_offset
        s = config.sensors
        self._groups: dict[str, list[_Linear]] = {
            table: [_linear(c, config) for c in SENSOR_CHANNELS if c.table == table]
            for table, _ in LINEAR_GROUPS
        }
        self._current = s.current
        self._current_name = next(c.name for c in SENSOR_CHANNELS if c.table == "current")
        self._incl = s.inclinometer
        self._incl_channels = [c for c in SENSOR_CHANNELS if c.table == "inclinometer"]

    # ----------------------------------------------------------------- motors

    def motor_bytes(self, values: np.ndarray) -> np.ndarray:
        """(19,) motor values -> (32,) uint8 servo bytes (unused channels 128). Values are clipped."""
        m = np.clip(np.clip(np.asarray(values, dtype=float), -1.0, 1.0) + self._offset, -1.0, 1.0)
        scaled = ((m + 1.0) / 2.0) * (self._at_plus - self._at_minus) + self._at_minus
        out = np.full(N_CHANNELS, IDLE_BYTE, dtype=np.uint8)
        out[self._motor_index] = np.trunc(scaled).astype(np.uint8)
        return out

    def encode_motors(self, values: np.ndarray) -> bytes:
        """(19,) motor values in [-1, 1] -> the 34-byte motor frame."""
        return bytes([MOTOR_HEADER]) + self.motor_bytes(values).tobytes() + bytes([SYNC])

    def decode_motors(self, frame: bytes) -> np.ndarray:
        """A 34-byte motor frame -> (19,) motor values (the inverse of :meth:`encode_motors`)."""
        if len(frame) != MOTOR_FRAME_LEN or frame[0] != MOTOR_HEADER or frame[-1] != SYNC:
            raise FrameError(f"not a motor frame ({len(frame)} bytes, header {frame[:1].hex() or '-'})")
        raw = np.frombuffer(frame, dtype=np.uint8, offset=1, count=N_CHANNELS)[self._motor_index]
        # Truncation maps every v in [k, k + 1) to byte k; v never exceeds the range's top, so the top
        # byte stands for exactly one value.
        k = raw.astype(float)
        top = np.maximum(self._at_minus, self._at_plus)
        centre = (k + np.minimum(k + 1.0, top)) / 2.0
        m = np.clip((centre - self._at_minus) / (self._at_plus - self._at_minus) * 2.0 - 1.0, -1.0, 1.0)
        return np.clip(m - self._offset, -1.0, 1.0)

    # ----------------------------------------------------------------- sensors

    def wired_channels(self) -> dict[int, SensorChannel]:
        """Reply channel (1..32) -> the sensor wired to it (only wired ones)."""
        specs = ((ch.spec(self.config.sensors).channel, ch) for ch in SENSOR_CHANNELS)
        return {number: ch for number, ch in specs if number is not None}

    def installed(self, channel: SensorChannel) -> bool:
        """False for an inclinometer axis when the wiring says no inclinometer is fitted (it reads NaN)."""
        return channel.table != "inclinometer" or self._incl.installed

    def channel_names(self) -> dict[int, str]:
        """Reply channel (1..32) -> the name of the sensor wired to it, ``(not installed)`` where so."""
        return {
            number: ch.name + ("" if self.installed(ch) else " (not installed)")
            for number, ch in self.wired_channels().items()
        }

    def decode_reply(self, frame: bytes, t: float = 0.0) -> DecodedReply:
        """A 33-byte reply -> raw bytes, scaled reading, flags. Raises FrameError if it is not a reply."""
        if len(frame) != REPLY_LEN or frame[-1] != SYNC:
            raise FrameError(f"not a sensor reply ({len(frame)} bytes, last byte {frame[-1:].hex() or '-'})")
        raw = np.frombuffer(frame, dtype=np.uint8, count=N_CHANNELS).copy()
        flags: list[str] = []
        values = {name: self._scale_group(group, raw, flags) for name, group in self._groups.items()}
        reading = SensorReading(
            t=t,
            foot_contact=values["foot_contact"],
            ultrasonic=values["ultrasonic"],
            ir=values["ir"],
            light=values["light"],
            current_a=self._scale_current(raw, flags),
            inclinometer_deg=self._scale_inclinometer(raw, flags),
        )
        return DecodedReply(raw=raw, reading=reading, out_of_range=tuple(flags))

    def _scale_group(self, group: list[_Linear], raw: np.ndarray, flags: list[str]) -> np.ndarray:
        out = np.full(len(group), np.nan)
        for i, spec in enumerate(group):
            if spec.index < 0:
                continue
            x = int(raw[spec.index])
            if not spec.valid_min <= x <= spec.valid_max:
                flags.append(spec.name)
                continue
            value = (x - spec.raw_at_0) / (spec.raw_at_1 - spec.raw_at_0)
            out[i] = min(1.0, max(0.0, value))
        return out

    def _scale_current(self, raw: np.ndarray, flags: list[str]) -> float:
        c = self._current
        if c.channel is None:
            return math.nan
        amps = (int(raw[c.channel - 1]) * c.volts_per_count - c.zero_v) / c.volts_per_amp
        if abs(amps) > c.max_abs_a:
            flags.append(self._current_name)
            return math.nan
        return amps

    def _scale_inclinometer(self, raw: np.ndarray, flags: list[str]) -> np.ndarray:
        out = np.full(2, np.nan)
        if not self._incl.installed:
            return out
        for ch in self._incl_channels:
            axis = getattr(self._incl, str(ch.key))
            if axis.channel is None:
                continue
            arg = math.radians(axis.sign * (int(raw[axis.channel - 1]) - axis.center))
            if abs(arg) > 1.0:
                flags.append(ch.name)
                continue
            out[ch.index] = math.degrees(math.asin(arg))
        return out

    def reply_bytes(self, reading: SensorReading) -> np.ndarray:
        """A reading -> (32,) uint8 raw bytes, the inverse of the scalings (for the virtual board).

        Each value is clipped to its scale's range and rounded to the nearest byte; a NaN sends the byte
        that reads as 0 (a real board always sends some byte). Unwired channels send 128.
        """
        out = np.full(N_CHANNELS, IDLE_BYTE, dtype=np.uint8)
        for name, group in self._groups.items():
            for spec, value in zip(group, np.asarray(getattr(reading, name), dtype=float), strict=True):
                if spec.index < 0:
                    continue
                v = float(value) if math.isfinite(value) else 0.0
                v = min(1.0, max(0.0, v))
                out[spec.index] = _byte(spec.raw_at_0 + v * (spec.raw_at_1 - spec.raw_at_0))
        c = self._current
        if c.channel is not None:
            amps = reading.current_a if math.isfinite(reading.current_a) else 0.0
            out[c.channel - 1] = _byte((amps * c.volts_per_amp + c.zero_v) / c.volts_per_count)
        if self._incl.installed:
            for ch in self._incl_channels:
                axis = getattr(self._incl, str(ch.key))
                if axis.channel is None:
                    continue
                deg = ch.value(reading)
                d = deg if math.isfinite(deg) else 0.0
                incl = math.degrees(math.sin(math.radians(min(90.0, max(-90.0, d)))))
                out[axis.channel - 1] = _byte(axis.center + axis.sign * incl)
        return out

    def encode_reply(self, reading: SensorReading) -> bytes:
        """A reading -> the 33-byte sensor reply."""
        return self.reply_bytes(reading).tobytes() + bytes([SYNC])


def _byte(x: float) -> int:
    return int(min(255, max(0, round(x))))


@dataclass(slots=True)
class ReplyDecoder:
    """Assembles a sensor reply from the bytes read after a request, re-synchronising on the sync byte.

    The board sends nothing but replies, and only on request; so after a request the reply is the
    *last* 33 bytes received when they end in the sync byte. Bytes before it (a late reply to an earlier
    request, line noise) are discarded. Data bytes may themselves be 0, so a candidate found after
    garbage is only trusted once the line has gone quiet (the driver waits ``resync_quiet_s``); when
    exactly 33 bytes arrived and nothing more is waiting (the normal case) there is nothing to
    resynchronise and no wait. The protocol has no sequence number: a late reply to the previous request
    that arrives alone and complete cannot be told from this step's, so such a step reads data one step
    old (the next step's flush drops the reply it displaced).
    """

    buffer: bytearray = field(default_factory=bytearray)
    bytes_seen: int = 0
    """All bytes fed since creation."""
    bytes_discarded: int = 0
    """Bytes that were not part of an accepted reply (garbage, fragments)."""

    def reset(self) -> None:
        """Start a new request: whatever is left is garbage."""
        self.bytes_discarded += len(self.buffer)
        self.buffer.clear()

    def feed(self, data: bytes) -> None:
        self.bytes_seen += len(data)
        self.buffer.extend(data)
        if len(self.buffer) > MAX_BUFFER:
            cut = len(self.buffer) - MAX_BUFFER
            del self.buffer[:cut]
            self.bytes_discarded += cut

    def candidate(self) -> bytes | None:
        """The last 33 bytes if they end in the sync byte, else None."""
        if len(self.buffer) >= REPLY_LEN and self.buffer[-1] == SYNC:
            return bytes(self.buffer[-REPLY_LEN:])
        return None

    @property
    def clean(self) -> bool:
        """Exactly one reply and nothing else has arrived."""
        return len(self.buffer) == REPLY_LEN and self.buffer[-1] == SYNC

    def accept(self) -> bytes:
        """Take the candidate; the bytes before it count as discarded. Raises FrameError if there is none."""
        frame = self.candidate()
        if frame is None:
            raise FrameError(f"no complete reply in {len(self.buffer)} bytes")
        self.bytes_discarded += len(self.buffer) - REPLY_LEN
        self.buffer.clear()
        return frame


@dataclass(frozen=True, slots=True)
class SensorRequest:
    """The driver asked for sensors."""


@dataclass(frozen=True, slots=True)
class MotorFrame:
    """The driver sent a motor frame (34 bytes, header and terminator included)."""

    frame: bytes


@dataclass(slots=True)
class CommandParser:
    """The board's side: splits the byte stream from the driver into requests and motor frames.

    A byte that starts neither (or a motor frame whose 34th byte is not the terminator) is skipped and
    counted; parsing resumes at the next byte, so a lost or extra byte costs at most one command.
    """

    buffer: bytearray = field(default_factory=bytearray)
    skipped: int = 0
    """Bytes that were not part of a command."""

    def feed(self, data: bytes) -> Iterator[SensorRequest | MotorFrame]:
        """Add bytes; yield every complete command in order."""
        self.buffer.extend(data)
        buf = self.buffer
        i = 0
        while i < len(buf):
            head = buf[i]
            if head == REQUEST[0]:
                if len(buf) - i < len(REQUEST):
                    break
                if buf[i + 1] == REQUEST[1]:
                    yield SensorRequest()
                    i += len(REQUEST)
                    continue
            elif head == MOTOR_HEADER:
                if len(buf) - i < MOTOR_FRAME_LEN:
                    break
                if buf[i + MOTOR_FRAME_LEN - 1] == SYNC:
                    yield MotorFrame(bytes(buf[i : i + MOTOR_FRAME_LEN]))
                    i += MOTOR_FRAME_LEN
                    continue
            self.skipped += 1
            i += 1
        del buf[:i]
        if len(buf) > MAX_BUFFER:
            self.skipped += len(buf)
            buf.clear()
