"""The one way amosctl reads a log: :func:`open_log` -> :class:`LogReader`.

Hardened against damaged and hostile files (see :mod:`amosctl.runtime.log.mcapscan`): bounded record,
decompression and image sizes, CRCs checked, and every problem is one :class:`LogError` naming the file,
the byte offset and what is wrong. Nothing a file contains can crash the program or exhaust memory.

Two modes:

- ``open_log(path)`` (strict, the default): the file must be complete and intact. Opening checks the whole
  container (framing, data-section and summary CRCs, footer) without decompressing; iterating checks each
  chunk's size and CRC and each payload's schema. Any problem raises :class:`LogError`. A file without a
  footer (a killed run, ``*.mcap.active``) is refused with a hint to run ``amosctl recover``.
- ``open_log(path, salvage=True)``: yields everything valid up to the first problem, then stops quietly and
  reports it in :attr:`LogReader.damage` (offset, reason, bytes dropped); ``amosctl recover`` salvages
  with the same rule.

Memory: one record (``max_record_bytes``) and one decompressed chunk (``max_chunk_uncompressed_bytes``) at
a time, messages streamed one by one, definitions and metadata up to ``max_table_bytes`` — whatever the file
size or contents. Each iterator re-reads the file; the reader keeps no index and no open file.

Metadata is ``dict[record name -> dict[str, str]]``; :attr:`LogReader.run` is the ``amosctl.run`` record
(version, profile, calibration, driver, world, seed, ...). If a name repeats, later keys update earlier ones.

A step is yielded only when all three of its messages (sensors, motors, controller) are present; an
incomplete last step (a run killed between them) is dropped.
"""

from __future__ import annotations

import base64
import binascii
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from amosctl.robot import CameraFrame, MotorCommand, SensorReading
from amosctl.runtime.log import codec
from amosctl.runtime.log.config import ReaderLimits
from amosctl.runtime.log.errors import LogError
from amosctl.runtime.log.mcapscan import (
    Channel,
    Malformed,
    Message,
    MetadataBudget,
    Op,
    Schema,
    Tables,
    outer_records,
    record_items,
)
from amosctl.runtime.log.schemas import (
    LOG_START_KEY,
    READABLE_FORMATS,
    RUN_METADATA,
    TOPIC_BODY_TF,
    TOPIC_CAMERA,
    TOPIC_CONTROLLER,
    TOPIC_EVENTS,
    TOPIC_MOTORS,
    TOPIC_SCENE,
    TOPIC_SENSORS,
)

_STEP_TOPICS = (TOPIC_SENSORS, TOPIC_MOTORS, TOPIC_CONTROLLER)


@dataclass(slots=True)
class RecordedStep:
    """One logged controller step."""

    step: int
    t: float
    """Log time: seconds since run start."""
    sensors: SensorReading
    command: MotorCommand
    snapshot: dict[str, float]
    """Controller signals by name (empty when read with ``steps(snapshot=False)``)."""


RecordedTransforms = codec.Transforms


@dataclass(slots=True)
class RecordedEvent:
    """One logged event. In ``data``, a NaN was written as ``null`` and reads back as ``None``."""

    t: float
    kind: str
    data: dict[str, Any]


@dataclass(slots=True)
class RecordedFrame:
    """One logged camera frame, still encoded; :meth:`decode` checks its size before decoding."""

    t: float
    """Log time (s)."""
    stamp: float
    """The frame's own timestamp (foxglove ``timestamp``), seconds."""
    frame_id: str
    format: str
    data: bytes
    max_pixels: int = field(repr=False, default=4096 * 4096)
    file: str = field(repr=False, default="")

    def decode(self) -> CameraFrame:
        """The RGB image; raises LogError for an unsupported, oversized or corrupt image."""
        import cv2

        size = image_size(self.data)
        if size is None:
            raise LogError(self.file, f"camera frame at t={self.t:.3f} s is not a readable JPEG or PNG")
        w, h = size
        if w * h > self.max_pixels or w == 0 or h == 0:
            raise LogError(
                self.file,
                f"camera frame at t={self.t:.3f} s is {w}x{h}, over max_frame_pixels {self.max_pixels}",
            )
        try:
            bgr = cv2.imdecode(np.frombuffer(self.data, np.uint8), cv2.IMREAD_COLOR)
        except cv2.error:
            bgr = None
        if bgr is None:
            raise LogError(self.file, f"camera frame at t={self.t:.3f} s does not decode")
        return CameraFrame(pixels=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), t=self.stamp)


_JPEG_SOF = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})


def image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG IHDR or a JPEG SOF header, without decoding; None if not found."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        w, h = struct.unpack(">II", data[16:24])
        return w, h
    if data[:2] != b"\xff\xd8":
        return None
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker == 0xFF:
            pos += 1
            continue
        if 0xD0 <= marker <= 0xD9 or marker == 0x01:
            pos += 2
            continue
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        if marker in _JPEG_SOF:
            if pos + 9 > len(data):
                return None
            h, w = struct.unpack(">HH", data[pos + 5 : pos + 9])
            return w, h
        if length < 2:
            return None
        pos += 2 + length
    return None


@dataclass(frozen=True, slots=True)
class Damage:
    """Where a salvaged file stops being valid."""

    offset: int | None
    """Byte offset of the first bad record; None for a bad payload inside a valid chunk."""
    reason: str
    bytes_dropped: int
    """Bytes from ``offset`` to the end of the file (0 when ``offset`` is None)."""


@dataclass(frozen=True, slots=True)
class LogSummary:
    """What a log holds. ``steps`` counts complete steps; times are log times in seconds."""

    steps: int
    start_t: float
    end_t: float
    duration_s: float
    topics: dict[str, int]
    complete: bool
    """True if the file has a valid footer (the run finished and closed its log)."""
    damage: Damage | None


def open_log(path: str | Path, *, salvage: bool = False, limits: ReaderLimits | None = None) -> LogReader:
    """Open an amosctl log for reading (see the module docstring for the two modes)."""
    return LogReader(Path(path), salvage=salvage, limits=limits or ReaderLimits())


class LogReader:
    """A validated log file. Iterators re-read the file each time; the reader holds no file handle."""

    def __init__(self, path: Path, *, salvage: bool, limits: ReaderLimits) -> None:
        self.path = path
        self.salvage = salvage
        self.limits = limits
        self.metadata: dict[str, dict[str, str]] = {}
        self.damage: Damage | None = None
        self.complete = False
        self._size = 0
        self._index()

    # ------------------------------------------------------------ container pass

    def _error(self, message: str, offset: int | None = None) -> LogError:
        return LogError(self.path, message, offset=offset)

    def _open(self) -> tuple[Any, int]:
        try:
            f = open(self.path, "rb")  # noqa: SIM115 - closed by the callers' try/finally
            size = os.fstat(f.fileno()).st_size
        except FileNotFoundError:
            raise self._error("no such log file") from None
        except IsADirectoryError:
            raise self._error("is a directory, not a log file") from None
        except OSError as exc:
            raise self._error(f"cannot read: {exc.strerror or exc}") from None
        return f, size

    def _index(self) -> None:
        f, size = self._open()
        self._size = size
        budget = MetadataBudget(self.limits.max_table_bytes)
        try:
            for rec in outer_records(f, size, self.limits):
                if rec.opcode == Op.METADATA:
                    meta = budget.parse(rec)
                    self.metadata.setdefault(meta.name, {}).update(meta.data)
                elif rec.opcode == Op.FOOTER:
                    self.complete = True
        except Malformed as exc:
            if not self.salvage:
                hint = "; `amosctl recover` can salvage what precedes it" if exc.offset > 8 else ""
                raise self._error(exc.reason + hint, exc.offset) from None
            self.damage = Damage(exc.offset, exc.reason, size - exc.offset)
        except OSError as exc:
            raise self._error(f"cannot read: {exc.strerror or exc}") from None
        finally:
            f.close()
        run = self.metadata.get(RUN_METADATA)
        if run is None:
            raise self._error(f"not an amosctl log (no {RUN_METADATA!r} metadata record)")
        fmt = run.get("log_format", "")
        if fmt not in READABLE_FORMATS:
            raise self._error(
                f"log format {fmt!r} is not supported (this amosctl reads {', '.join(READABLE_FORMATS)})"
            )
        self.format = fmt
        """The log format version (``1`` or ``2``: amosctl/runtime/log/schemas.py)."""
        start = run.get(LOG_START_KEY, "0")
        if not start.isdigit() or len(start) > 20:
            raise self._error(f"metadata {LOG_START_KEY!r} is not a time in ns: {start[:40]!r}")
        self.start_ns = int(start)
        """Wall clock at log time 0 (ns since 1970); 0 for a format 1 log."""

    @property
    def run(self) -> dict[str, str]:
        """The ``amosctl.run`` metadata (version, profile, calibration, driver, world, seed, ...)."""
        return self.metadata[RUN_METADATA]

    # ------------------------------------------------------------ message pass

    def _stop(self, exc: Malformed, size: int) -> None:
        """In salvage mode record the first damage found while iterating; in strict mode raise."""
        if not self.salvage:
            raise self._error(exc.reason, exc.offset) from None
        if self.damage is None or self.damage.offset is None or exc.offset < self.damage.offset:
            self.damage = Damage(exc.offset, exc.reason, size - exc.offset)

    def records(self) -> Iterator[Schema | Channel | Message]:
        """Schemas, channels and messages in file order, each validated (chunks decompressed one at a time).

        Re-reads the container (up to the size seen at open) rather than keeping an index, so memory stays
        bounded by the limits whatever the file size.
        """
        f, _ = self._open()
        tables = Tables(self.limits.max_table_bytes)
        try:
            container = outer_records(f, self._size, self.limits)
            while True:
                try:
                    rec = next(container, None)
                    if rec is None:
                        return
                    for item in record_items(rec, self.limits):
                        tables.check(item, rec.offset)
                        yield item
                except Malformed as exc:
                    self._stop(exc, self._size)
                    return
        except OSError as exc:
            raise self._error(f"cannot read: {exc.strerror or exc}") from None
        finally:
            f.close()

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[Channel, Message]]:
        """(channel, message) pairs in file order, optionally only for ``topics``."""
        wanted = None if topics is None else frozenset(topics)
        channels: dict[int, Channel] = {}
        for item in self.records():
            if isinstance(item, Channel):
                channels[item.id] = item
            elif isinstance(item, Message):
                channel = channels[item.channel_id]
                if wanted is None or channel.topic in wanted:
                    yield channel, item

    def _payload_error(self, exc: codec.PayloadError, topic: str, seq: int) -> bool:
        """Strict: raise. Salvage: record and tell the caller to stop."""
        message = f"bad {topic} message (sequence {seq}): {exc}"
        if not self.salvage:
            raise self._error(message) from None
        if self.damage is None:
            self.damage = Damage(None, message, 0)
        return True

    def steps(self, *, snapshot: bool = True) -> Iterator[RecordedStep]:
        """Every complete step in file order. ``snapshot=False`` skips decoding the controller signals."""
        pending: tuple[int, float, SensorReading] | None = None
        command: MotorCommand | None = None
        for channel, msg in self.messages(_STEP_TOPICS):
            topic = channel.topic
            try:
                if topic == TOPIC_SENSORS:
                    if pending is not None and not self.salvage:
                        raise codec.PayloadError(f"step {pending[0]} has no controller message")
                    pending, command = codec.decode_sensors(msg.data, self.format), None
                elif pending is None:
                    raise codec.PayloadError("not preceded by a sensors message of the same step")
                elif topic == TOPIC_MOTORS:
                    step, command = codec.decode_motors(msg.data, self.format)
                    if step != pending[0]:
                        raise codec.PayloadError(f"step {step} follows sensors of step {pending[0]}")
                else:
                    if command is None:
                        raise codec.PayloadError(f"step {pending[0]} has no motors message")
                    if snapshot:
                        step, values = codec.decode_controller(msg.data)
                    else:
                        step, values = pending[0], {}
                    if step != pending[0]:
                        raise codec.PayloadError(f"step {step} follows sensors of step {pending[0]}")
                    yield RecordedStep(step, pending[1], pending[2], command, values)
                    pending, command = None, None
            except codec.PayloadError as exc:
                self._payload_error(exc, topic, msg.sequence)
                return

    def seconds(self, log_time_ns: int) -> float:
        """A message's log time as seconds since the start of the run (what the ``t`` fields hold)."""
        return (log_time_ns - self.start_ns) / 1e9

    def scene(self) -> dict[str, Any] | None:
        """The first ``foxglove.SceneUpdate`` of the log (the body's and the world's shapes), checked
        for the fields :mod:`amosctl.view.video` uses; None when the log has none (an MBoard run, a
        format 1 log)."""
        for channel, msg in self.messages((TOPIC_SCENE,)):
            try:
                obj = codec.loads(msg.data)
                entities = obj.get("entities")
                if type(entities) is not list or not all(
                    isinstance(e, dict) and isinstance(e.get("frame_id"), str) for e in entities
                ):
                    raise codec.PayloadError("a scene needs 'entities', each with a string 'frame_id'")
            except codec.PayloadError as exc:
                self._payload_error(exc, channel.topic, msg.sequence)
                return None
            return obj
        return None

    def link_poses(self) -> Iterator[RecordedTransforms]:
        """Every ``foxglove.FrameTransforms`` message in file order: the link poses of one step."""
        for channel, msg in self.messages((TOPIC_BODY_TF,)):
            try:
                yield codec.decode_transforms(msg.data, self.seconds(msg.log_time))
            except codec.PayloadError as exc:
                self._payload_error(exc, channel.topic, msg.sequence)
                return

    def events(self) -> Iterator[RecordedEvent]:
        """Every event in file order."""
        for channel, msg in self.messages((TOPIC_EVENTS,)):
            try:
                obj = codec.loads(msg.data)
                t, kind, data = obj.get("t"), obj.get("kind"), obj.get("data")
                if type(t) not in (float, int) or not isinstance(kind, str) or not isinstance(data, dict):
                    raise codec.PayloadError(
                        "an event needs a number 't', a string 'kind' and an object 'data'"
                    )
            except codec.PayloadError as exc:
                self._payload_error(exc, channel.topic, msg.sequence)
                return
            yield RecordedEvent(float(t), kind, data)

    def park_step(self) -> int | None:
        """The step where the run's final park began (its first ``park`` event), None if it never parked.
        The steps from there on are the legs easing to the park pose, not walking: a measure of the walk
        stops before them."""
        for event in self.events():
            step = event.data.get("step")
            if event.kind == "park" and type(step) is int:
                return step
        return None

    def frames(self) -> Iterator[RecordedFrame]:
        """Every camera frame in file order, still encoded (see :meth:`RecordedFrame.decode`)."""
        for channel, msg in self.messages((TOPIC_CAMERA,)):
            try:
                obj = codec.loads(msg.data)
                stamp, data, fmt = obj.get("timestamp"), obj.get("data"), obj.get("format")
                frame_id = obj.get("frame_id", "")
                if not isinstance(stamp, dict) or not isinstance(data, str) or not isinstance(fmt, str):
                    raise codec.PayloadError("an image needs 'timestamp', a base64 'data' and a 'format'")
                sec, nsec = stamp.get("sec"), stamp.get("nsec")
                if type(sec) is not int or type(nsec) is not int or not isinstance(frame_id, str):
                    raise codec.PayloadError("'timestamp' needs integer 'sec' and 'nsec'")
                raw = base64.b64decode(data, validate=True)
            except binascii.Error:
                self._payload_error(codec.PayloadError("'data' is not base64"), channel.topic, msg.sequence)
                return
            except codec.PayloadError as exc:
                self._payload_error(exc, channel.topic, msg.sequence)
                return
            yield RecordedFrame(
                t=self.seconds(msg.log_time),
                stamp=(sec * 1_000_000_000 + nsec - self.start_ns) / 1e9,
                frame_id=frame_id,
                format=fmt,
                data=raw,
                max_pixels=self.limits.max_frame_pixels,
                file=str(self.path),
            )

    def summary(self) -> LogSummary:
        """Counts per topic, number of complete steps and the time span, from one pass over the messages."""
        counts: dict[str, int] = {}
        first = last = None
        for channel, msg in self.messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if first is None or msg.log_time < first:
                first = msg.log_time
            if last is None or msg.log_time > last:
                last = msg.log_time
        start = 0.0 if first is None else self.seconds(first)
        end = 0.0 if last is None else self.seconds(last)
        steps = min(counts.get(topic, 0) for topic in _STEP_TOPICS)
        return LogSummary(steps, start, end, end - start, counts, self.complete, self.damage)
