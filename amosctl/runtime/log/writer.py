"""Writing a run's log: :class:`LogWriter`.

Crash safety (measured, see docs/logging.md#crash-safety): the ``mcap`` writer keeps the open chunk in memory,
so a killed process loses it. The writer therefore closes the chunk and hands it to the OS at least once per
``flush_interval_s`` of log time (1 s by default: a SIGKILL loses at most ~1 s), and writes to
``<path>.active``, renamed to ``<path>`` only by :meth:`LogWriter.close`.

The writer holds an exclusive ``flock`` on its ``.active`` file for its whole life, so a second writer of
the same log is refused at once; a leftover ``.active`` whose lock is free is a run that did not finish:
``amosctl recover`` salvages it and a new writer refuses it, unless it holds nothing to salvage (empty, or
cut inside the MCAP header), in which case it is reused with a note. ``<path>`` itself is checked by
:func:`amosctl.outputs.check_output` (a finished amosctl log is replaced, anything else only with
``force``), and the final rename checks that the ``.active`` file is still the one this writer opened
(docs/logging.md#output-paths-and-the-active-lock). Metadata (provenance: version, profile, calibration,
driver, world, seed, and whatever the caller adds, e.g. the profile and calibration TOML texts) is the first
thing written and goes to disk at once.

The data-section CRC is enabled too, so the reader verifies every byte before the summary.

Log times are the wall clock when the writer was made (``start_ns``, kept in the metadata as
``log_start_ns``) plus the step's time, so Foxglove's timeline shows the date of the run; the messages'
own ``t`` fields stay seconds since the start (amosctl/runtime/log/schemas.py). :meth:`LogWriter.write_body`
adds the simulator's body topics and, with the first one, the scene.
"""

from __future__ import annotations

import base64
import contextlib
import errno
import fcntl
import json
import math
import os
import stat
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from amosctl import __version__
from amosctl.drivers.base import BodyState
from amosctl.errors import AmosError
from amosctl.outputs import MCAP_LOG, check_output, mcap_header_state, replace_atomically
from amosctl.robot import MOTOR_NAMES, CameraFrame, MotorCommand, SensorReading
from amosctl.runtime.log import schemas
from amosctl.runtime.log.codec import BodyEncoder, StepEncoder, encode_json, scene_update, stamp
from amosctl.runtime.log.config import LogConfig
from amosctl.runtime.log.errors import LogError

ACTIVE_SUFFIX = ".active"
"""Suffix of a log that is still being written (or whose run was killed)."""


def active_path(path: Path) -> Path:
    """Where the log for ``path`` lives while it is being written: ``x.mcap`` -> ``x.mcap.active``."""
    return path.with_name(path.name + ACTIVE_SUFFIX)


def _log_time_ns(t: float, start_ns: int = 0) -> int:
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"log time must be a finite number of seconds >= 0, got {t!r}")
    return start_ns + round(t * 1e9)


class LogWriter:
    """Writes one run's MCAP log (see the module docstring); use as a context manager or call close()."""

    def __init__(
        self,
        path: Path,
        metadata: Mapping[str, str],
        snapshot_names: Sequence[str],
        config: LogConfig | None = None,
        *,
        force: bool = False,
        option: str | None = None,
        start_ns: int | None = None,
    ) -> None:
        self.path = check_output(path, MCAP_LOG, force=force, option=option)
        self.start_ns = time.time_ns() if start_ns is None else int(start_ns)
        """Wall clock (ns since 1970) at log time 0."""
        self._body: BodyEncoder | None = None
        self.active = active_path(self.path)
        self.config = config or LogConfig()
        self._encoder = StepEncoder(snapshot_names)
        self._closed = False
        self._next_flush_t = self.config.flush_interval_s
        self._steps = 0
        self.location = self.active
        """Where this writer's data is: ``.active`` while writing (and when finishing failed), the final
        path once renamed, or the copy made when ``.active`` was taken away (see :meth:`close`)."""
        self.notes: list[str] = []
        """What the writer decided on its own that the user should hear (a stale ``.active`` reused)."""
        run = {str(k): str(v) for k, v in metadata.items()}
        run.setdefault("version", __version__)
        run["log_format"] = schemas.LOG_FORMAT_VERSION
        run[schemas.LOG_START_KEY] = str(self.start_ns)
        run["snapshot_names"] = json.dumps(list(self._encoder.snapshot_names))
        self.metadata = run
        self._lock_fd: int | None = _open_active(self.active, force=force, notes=self.notes)
        try:
            self._start(run)
        except BaseException:
            # nothing worth keeping was written: leave no stub that would block the next run
            self._release(remove=True)
            raise

    def _start(self, run: dict[str, str]) -> None:
        """The header, the run metadata (to disk at once) and the channels."""
        from mcap.writer import Writer

        assert self._lock_fd is not None
        self._file = open(os.dup(self._lock_fd), "wb")  # noqa: SIM115 - closed in close()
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
            self._ch_tf = self._channel(schemas.TOPIC_BODY_TF, schemas.tf_schema())
            self._ch_pose = self._channel(schemas.TOPIC_BODY_POSE, schemas.pose_schema())
            self._ch_feet = self._channel(schemas.TOPIC_BODY_FEET, schemas.feet_schema())
            self._ch_joints = self._channel(
                schemas.TOPIC_BODY_JOINTS, schemas.joints_schema(), {"names": ",".join(MOTOR_NAMES)}
            )
            self._ch_scene = self._channel(schemas.TOPIC_SCENE, schemas.scene_schema())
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
        ns = _log_time_ns(t, self.start_ns)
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
        ns = _log_time_ns(t, self.start_ns)
        data_json = encode_json(dict(data or {}))
        payload = f'{{"t":{float(t)!r},"kind":{json.dumps(str(kind))},"data":{data_json}}}'
        with self._io():
            self._w.add_message(self._ch_events, ns, payload.encode(), ns, self._event_seq)
        self._event_seq += 1

    def write_frame(self, t: float, frame: CameraFrame, frame_id: str = "camera") -> None:
        """Log one camera frame as ``foxglove.CompressedImage`` (JPEG or PNG, see LogConfig)."""
        import cv2

        self._check_open()
        ns = _log_time_ns(t, self.start_ns)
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
        stamp_ns = _log_time_ns(frame.t if math.isfinite(frame.t) and frame.t >= 0 else t, self.start_ns)
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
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

    def write_body(self, step: int, t: float, body: BodyState) -> None:
        """Log the simulator's body at step ``step``: trunk pose, feet and joints every step, the link
        transforms every :data:`~amosctl.runtime.log.schemas.TF_EVERY_STEPS` steps (and on the first
        call), and the scene (``body.geometry``) once, with the first call."""
        self._check_open()
        ns = _log_time_ns(t, self.start_ns)
        seq = step & 0xFFFFFFFF
        first = self._body is None
        if self._body is None or self._body.frames != body.frames:
            self._body = BodyEncoder(body.frames, body.parents)
        enc = self._body
        when = stamp(ns)
        with self._io():
            add = self._w.add_message
            if first:
                add(self._ch_scene, ns, scene_update(when, body.geometry), ns, 0)
            if first or step % schemas.TF_EVERY_STEPS == 0:
                add(self._ch_tf, ns, enc.tf(when, body.translation, body.rotation), ns, seq)
            add(self._ch_pose, ns, enc.pose(when, body.trunk_position, body.trunk_orientation), ns, seq)
            add(self._ch_feet, ns, enc.feet(step, t, body.foot_position, body.foot_force_n), ns, seq)
            add(self._ch_joints, ns, enc.joints(step, t, body.joint_angles_rad), ns, seq)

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
        try:
            with self._io():
                try:
                    self._w.finish()
                finally:
                    self._file.close()
            self._rename()
        finally:
            self._release(remove=False)

    def _rename(self) -> None:
        """``.active`` -> the final path, only if ``.active`` is still this writer's file; otherwise (it
        was deleted or replaced while the run went on) the data is copied to a new file the error names."""
        assert self._lock_fd is not None  # released only after this
        own = _identity(self._lock_fd)
        try:
            st = os.lstat(self.active)
            current: tuple[int, int] | None = (st.st_dev, st.st_ino)
        except OSError:
            current = None
        if current != own:
            saved = self._save_orphan()
            if saved is not None:
                self.location = saved
            where = f"this run's log was saved to {saved}" if saved else "this run's log could not be saved"
            raise LogError(
                self.active,
                f"was deleted or replaced by someone else while this run wrote it; {where}",
            )
        try:
            check_output(self.path, MCAP_LOG, force=True)
            replace_atomically(self.active, self.path, expected_inode=own)
            self.location = self.path
        except (AmosError, OSError) as exc:
            why = exc.message if isinstance(exc, AmosError) else (exc.strerror or str(exc))
            raise LogError(
                self.active,
                f"finished, but not renamed to {self.path} ({why}); the complete log is this file",
            ) from None

    def _save_orphan(self) -> Path | None:
        """Copy this writer's file (still open, though no longer at ``.active``) to a new exclusive file
        next to the log; its path, or None when that fails too."""
        from amosctl.outputs import exclusive_temp

        assert self._lock_fd is not None
        try:
            fd, tmp = exclusive_temp(self.path.with_name(self.path.name + f".orphan-{os.getpid()}"))
        except OSError:
            return None
        try:
            offset = 0
            while chunk := os.pread(self._lock_fd, 1 << 20, offset):
                os.write(fd, chunk)
                offset += len(chunk)
        except OSError:
            os.close(fd)
            tmp.unlink(missing_ok=True)
            return None
        os.close(fd)
        final = tmp.with_name(tmp.name.removesuffix(".tmp") + ".mcap")
        try:
            os.link(tmp, final)  # never over an existing file
        except OSError:
            return tmp
        tmp.unlink(missing_ok=True)
        return final

    def _release(self, *, remove: bool) -> None:
        """Drop the lock (close its fd); with ``remove``, first delete ``.active`` if it is still ours."""
        fd = getattr(self, "_lock_fd", None)
        if fd is None:
            return
        self._lock_fd = None
        if remove:
            file = getattr(self, "_file", None)
            if file is not None and not file.closed:
                with contextlib.suppress(OSError):
                    file.close()
            try:
                st = os.lstat(self.active)
                if (st.st_dev, st.st_ino) == _identity(fd):
                    self.active.unlink()
            except OSError:
                pass
        os.close(fd)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _identity(fd: int) -> tuple[int, int]:
    st = os.fstat(fd)
    return st.st_dev, st.st_ino


def _open_active(active: Path, *, force: bool, notes: list[str]) -> int:
    """Open (creating it) and lock the ``.active`` file of a new log; its fd, which holds the lock.

    Refused (LogError): a symbolic link or a non-file at ``.active``; a lock held by another process (a
    run writing this log now); a leftover of a killed run with data to salvage. Reused with a note: a
    leftover whose lock is free and that holds nothing (empty, or cut inside the MCAP header), as a run
    that could not write its header (a full disk) leaves; anything else only with ``force``."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        active.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(active, flags | os.O_EXCL, 0o666)
        created = True
    except FileExistsError:
        created = False
        try:
            fd = os.open(active, flags | os.O_NONBLOCK)
        except OSError as exc:
            why = "is a symbolic link" if exc.errno == errno.ELOOP else (exc.strerror or str(exc))
            raise LogError(active, f"{why}; not used as a log (move it away)") from None
    except OSError as exc:
        raise LogError(active, f"cannot create log file: {exc.strerror or exc}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise LogError(active, "is not a regular file; not used as a log (move it away)")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LogError(
                active,
                "is being written by another amosctl process right now (it holds the lock); "
                "give this run another --log, or wait for that run to finish",
            ) from None
        if not created:
            _take_over_leftover(active, fd, force=force, notes=notes)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _take_over_leftover(active: Path, fd: int, *, force: bool, notes: list[str]) -> None:
    """Decide about a leftover ``.active`` whose lock is free (see :func:`_open_active`); truncates it
    when it is reused."""
    size = os.fstat(fd).st_size
    state = mcap_header_state(os.pread(fd, 4096, 0))
    if state == "amosctl" or (state == "other" and not force):
        what = (
            "a run writing this log did not finish (no other process holds its lock)"
            if state == "amosctl"
            else "exists and is not an amosctl log being written"
        )
        raise LogError(
            active,
            f"{what}. Salvage it with `amosctl recover {active}`, or move it away, then run again",
        )
    reason = "held nothing" if size == 0 else f"held {size} bytes and no complete log header"
    if state == "other":
        reason = f"held {size} bytes that are not an amosctl log; replaced (--force)"
    notes.append(f"{active}: a leftover of a run that did not finish {reason}; reused for this log")
    os.ftruncate(fd, 0)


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
