"""Writing a run's log: :class:`LogWriter`.

Crash safety (measured, see docs/logging.md#crash-safety): the ``mcap`` writer keeps the open chunk in memory,
so a killed process loses it. The writer therefore closes the chunk and hands it to the OS at least once per
``flush_interval_s`` of log time (1 s by default: a SIGKILL loses at most ~1 s), and writes to
``<path>.active``, renamed to ``<path>`` only by :meth:`LogWriter.close`. A leftover ``.active`` file is a run
that did not finish; ``amosctl recover`` salvages it, and a new writer refuses to overwrite it (a finished
``<path>`` is replaced). Metadata (provenance: version, profile, calibration,
driver, world, seed, and whatever the caller adds, e.g. the profile and calibration TOML texts) is the first
thing written and goes to disk at once.

The data-section CRC is enabled too, so the reader verifies every byte before the summary.
"""

from __future__ import annotations

import base64
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from amosctl import __version__
from amosctl.robot import MOTOR_NAMES, CameraFrame, MotorCommand, SensorReading
from amosctl.runtime.log import schemas
from amosctl.runtime.log.codec import StepEncoder, encode_json
from amosctl.runtime.log.config import LogConfig
from amosctl.runtime.log.errors import LogError

ACTIVE_SUFFIX = ".active"
"""Suffix of a log that is still being written (or whose run was killed)."""


def active_path(path: Path) -> Path:
    """Where the log for ``path`` lives while it is being written: ``x.mcap`` -> ``x.mcap.active``."""
    return path.with_name(path.name + ACTIVE_SUFFIX)


def _log_time_ns(t: float) -> int:
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"log time must be a finite number of seconds >= 0, got {t!r}")
    return round(t * 1e9)


class LogWriter:
    """Writes one run's MCAP log (see the module docstring); use as a context manager or call close()."""

    def __init__(
        self,
        path: Path,
        metadata: Mapping[str, str],
        snapshot_names: Sequence[str],
        config: LogConfig | None = None,
    ) -> None:
        from mcap.writer import Writer

        self.path = Path(path)
        self.active = active_path(self.path)
        self.config = config or LogConfig()
        self._encoder = StepEncoder(snapshot_names)
        self._closed = False
        self._next_flush_t = self.config.flush_interval_s
        self._steps = 0
        if self.active.exists():
            raise LogError(
                self.active,
                "exists: a run writing this log did not finish. Salvage it with "
                f"`amosctl recover {self.active}` or delete it, then run again",
            )
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.active, "xb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise LogError(self.active, f"cannot create log file: {exc.strerror or exc}") from None
        run = {str(k): str(v) for k, v in metadata.items()}
        run.setdefault("version", __version__)
        run["log_format"] = schemas.LOG_FORMAT_VERSION
        run["snapshot_names"] = json.dumps(list(self._encoder.snapshot_names))
        self.metadata = run
        with self._io():
            w = Writer(
                self._file,
                chunk_size=self.config.chunk_size_bytes,
                compression=self.config.mcap_compression(),
                enable_data_crcs=True,
            )
            self._w = w
            w.start(profile="", library=f"amosctl/{__version__}")
            w.add_metadata(schemas.RUN_METADATA, run)
            self._file.flush()
            self._ch_sensors = self._channel(schemas.TOPIC_SENSORS, schemas.sensors_schema())
            self._ch_motors = self._channel(
                schemas.TOPIC_MOTORS, schemas.motors_schema(), {"names": ",".join(MOTOR_NAMES)}
            )
            self._ch_controller = self._channel(
                schemas.TOPIC_CONTROLLER, schemas.controller_schema(self._encoder.snapshot_names)
            )
            self._ch_events = self._channel(schemas.TOPIC_EVENTS, schemas.event_schema())
            self._ch_camera = self._channel(schemas.TOPIC_CAMERA, schemas.camera_schema())
        self._event_seq = 0
        self._frame_seq = 0

    def _channel(self, topic: str, schema: dict[str, Any], metadata: dict[str, str] | None = None) -> int:
        sid = self._w.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
        return self._w.register_channel(topic, "json", sid, metadata or {})

    def _io(self) -> _IOGuard:
        return _IOGuard(self.active)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"log {self.path} is already closed")

    @property
    def steps_written(self) -> int:
        return self._steps

    def write_step(
        self, step: int, t: float, sensors: SensorReading, command: MotorCommand, snapshot: np.ndarray
    ) -> None:
        """Log one step (three messages at log time ``t`` s, sequence ``step``); flushes once per interval."""
        self._check_open()
        if step < 0:
            raise ValueError(f"step must be >= 0, got {step}")
        if snapshot.shape != (len(self._encoder.snapshot_names),):
            raise ValueError(
                f"snapshot has shape {snapshot.shape}, expected ({len(self._encoder.snapshot_names)},)"
            )
        ns = _log_time_ns(t)
        enc = self._encoder
        seq = step & 0xFFFFFFFF
        with self._io():
            add = self._w.add_message
            add(self._ch_sensors, ns, enc.sensors(step, t, sensors), ns, seq)
            add(self._ch_motors, ns, enc.motors(step, command), ns, seq)
            add(self._ch_controller, ns, enc.controller(step, snapshot), ns, seq)
            self._steps += 1
            if t >= self._next_flush_t:
                self.flush()
                self._next_flush_t = t + self.config.flush_interval_s

    def write_event(self, t: float, kind: str, data: Mapping[str, Any] | None = None) -> None:
        """Log one event (gait switch, searching/elevation onset, fault, terrain label, ...)."""
        self._check_open()
        ns = _log_time_ns(t)
        data_json = encode_json(dict(data or {}))
        payload = f'{{"t":{float(t)!r},"kind":{json.dumps(str(kind))},"data":{data_json}}}'
        with self._io():
            self._w.add_message(self._ch_events, ns, payload.encode(), ns, self._event_seq)
        self._event_seq += 1

    def write_frame(self, t: float, frame: CameraFrame, frame_id: str = "camera") -> None:
        """Log one camera frame as ``foxglove.CompressedImage`` (JPEG or PNG, see LogConfig)."""
        import cv2

        self._check_open()
        ns = _log_time_ns(t)
        pixels = np.ascontiguousarray(frame.pixels)
        if pixels.dtype != np.uint8 or pixels.ndim not in (2, 3):
            raise ValueError(f"camera frame must be HxW or HxWx3 uint8, got {pixels.dtype} {pixels.shape}")
        image = cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR) if pixels.ndim == 3 else pixels
        if self.config.frame_format == "jpeg":
            ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.config.jpeg_quality])
        else:
            ok, buf = cv2.imencode(".png", image)
        if not ok:
            raise ValueError("OpenCV could not encode the camera frame")
        stamp = frame.t if math.isfinite(frame.t) and frame.t >= 0 else t
        sec = int(stamp)
        nsec = min(round((stamp - sec) * 1e9), 999_999_999)
        payload = json.dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": frame_id,
                "data": base64.b64encode(buf.tobytes()).decode("ascii"),
                "format": self.config.frame_format,
            }
        )
        with self._io():
            self._w.add_message(self._ch_camera, ns, payload.encode(), ns, self._frame_seq)
        self._frame_seq += 1

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (no fsync)."""
        self._check_open()
        with self._io():
            self._w.flush()

    def close(self) -> None:
        """Finish the file (summary, footer) and rename ``.active`` to the final path. Idempotent."""
        if self._closed:
            return
        self._closed = True
        with self._io():
            try:
                self._w.finish()
            finally:
                self._file.close()
            os.replace(self.active, self.path)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class _IOGuard:
    """Turns an OSError while writing (disk full, removed directory) into a LogError naming the file."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __enter__(self) -> None:
        return None

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if isinstance(exc, OSError):
            raise LogError(self.path, f"cannot write log: {exc.strerror or exc}") from None
