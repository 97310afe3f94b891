"""The real robot over the MBoard serial board (pyserial): one sensor request/reply and one motor frame
per control step, with resynchronisation, timeouts as faults and a clear error when the link is lost.

Per step the loop calls :meth:`MBoardDriver.read` (flush stale input, send ``0x02 0x00``, assemble the
33-byte reply) and then :meth:`MBoardDriver.write` (pause, 34-byte motor frame, pause, as the original
code). A step that gets no valid reply within ``reply_timeout_s`` raises
:class:`~amosctl.drivers.base.DriverFault`, whose message names the port, the step, the last good step and
the bytes seen; how many of those in a row end the run is the loop's ``loop.fault_limit`` (one limit for
every body). A port that fails (USB unplugged) raises :class:`MBoardLinkLost` (a
:class:`~amosctl.drivers.base.DriverError`) at once. Nothing here prints; :meth:`diagnostics` gives the
counters and the flagged channels for the log.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any

import numpy as np
import serial

from amosctl.drivers.base import Driver, DriverError, DriverFault, DriverInfo
from amosctl.drivers.mboard.health import StuckMonitor
from amosctl.drivers.mboard.protocol import REPLY_LEN, REQUEST, DecodedReply, MBoardCodec, ReplyDecoder
from amosctl.drivers.mboard.wiring import MBoardConfig, check_port
from amosctl.robot import DEFAULT_STEP_S, MOTOR_NAMES, MotorCommand, SensorReading

try:  # a vanished tty fails in termios calls (tcflush) with termios.error, which is not an OSError
    import termios

    _TERMIOS_ERRORS: tuple[type[BaseException], ...] = (termios.error,)
except ImportError:  # pragma: no cover - not POSIX
    _TERMIOS_ERRORS = ()

PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, *_TERMIOS_ERRORS)
"""What a failing port raises (pyserial, the OS, termios)."""

POLL_S = 0.0005
"""Polling interval while reassembling a reply after garbage (s); only used off the normal path."""


class MBoardLinkLost(DriverError):
    """The serial link is gone: the port failed (unplugged, closed by the other side)."""


class MBoardDriver(Driver):
    """AMOS II over the MBoard. ``port`` (a device path, ``loop://``, or with ``allow_port_url`` any
    pyserial URL; see :func:`~amosctl.drivers.mboard.wiring.check_port`) overrides ``config.port``.

    Raises ConfigError for a URL port without ``allow_port_url``, before anything is opened.
    """

    def __init__(
        self, config: MBoardConfig, port: str | None = None, *, allow_port_url: bool = False
    ) -> None:
        self.config = config
        self.port = port or config.port
        if self.port:
            check_port(self.port, allow_port_url, "--port" if port else "mboard.port")
        self.codec = MBoardCodec(config)
        self._serial: serial.SerialBase | None = None
        self._decoder = ReplyDecoder()
        self._stuck = StuckMonitor(config)
        self._t0 = 0.0
        self._step = -1
        """Index of the current read: 0 is the first read after start(), -1 start()'s first contact."""
        self._good_steps = 0
        self._failed_steps = 0
        self._consecutive = 0
        self._last_good_step: int | None = None
        self._timeouts = 0
        self._resyncs = 0
        self._bytes_sent = 0
        self._last_frame: bytes | None = None
        self._last_error: str | None = None
        self._last_fault_what: str | None = None  # the bare reason of the last failed step (messages)
        self._flags: dict[str, str] = {}
        self.last_reply: DecodedReply | None = None
        """The last valid reply: raw bytes, reading and out-of-range flags (for ``mboard-check``)."""
        self._lost = False
        """The port failed: the link is gone for good (reads and writes raise MBoardLinkLost)."""

    # ----------------------------------------------------------------- contract

    @property
    def info(self) -> DriverInfo:
        return DriverInfo(
            name="mboard",
            step_s=DEFAULT_STEP_S,
            realtime=True,
            description=f"MBoard ({self.config.wiring}) on {self.port or '?'}",
        )

    def open(self) -> None:
        if self._serial is not None:
            return
        if not self.port:
            raise DriverError(
                "no serial port for the MBoard: pass --port (see `amosctl find-port`) or set [mboard] port"
            )
        try:
            self._serial = serial.serial_for_url(
                self.port,
                baudrate=self.config.baud,
                bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_NONE,
                stopbits=serial.STOPBITS_ONE,
                timeout=self.config.reply_timeout_s,
                write_timeout=self.config.write_timeout_s,
            )
        except (*PORT_ERRORS, ValueError) as exc:
            raise DriverError(
                f"cannot open the MBoard port {self.port}: {exc}. Check the device exists "
                "(`amosctl find-port`) and that you may use it (on Linux: the dialout group)."
            ) from None
        self._t0 = time.monotonic()

    def start(self) -> None:
        """First contact: one request must be answered, else the board is not there (a DriverError)."""
        self._require_open()
        self._t0 = time.monotonic()
        self._step = -2  # the contact read is step -1; the loop's first read is step 0, as in the log
        try:
            self.read()
        except MBoardLinkLost:  # the port failed: already the final word
            raise
        except DriverFault as exc:
            what = self._last_fault_what or str(exc)
            raise DriverError(
                f"the MBoard on {self.port} did not answer the first sensor request: {what}. Check the "
                f"cable, the board's power and the baud rate ({self.config.baud})."
            ) from None

    def read(self) -> SensorReading:
        """Raises DriverFault for a failed step, MBoardLinkLost once the port failed (and ever after).

        Writes still go out after failed reads while the port works, so that the loop can park.
        """
        ser = self._require_open()  # after a failed port: MBoardLinkLost
        self._step += 1
        try:
            ser.reset_input_buffer()
            ser.write(REQUEST)
            self._bytes_sent += len(REQUEST)
            frame = self._read_reply(ser)
        except serial.SerialTimeoutException:
            return self._fail("the sensor request could not be written in time")
        except PORT_ERRORS as exc:
            raise self._link_lost(f"the port failed ({exc})") from None
        if frame is None:
            self._timeouts += 1
            got = len(self._decoder.buffer)
            ms = self.config.reply_timeout_s * 1000.0
            return self._fail(f"no complete sensor reply within {ms:.0f} ms ({got} bytes received)")
        decoded = self.codec.decode_reply(frame, t=time.monotonic() - self._t0)
        self.last_reply = decoded
        flags = dict.fromkeys(decoded.out_of_range, "out_of_range")
        flags.update(dict.fromkeys(self._stuck.update(decoded.raw), "stuck"))
        self._flags = flags
        self._consecutive = 0
        self._good_steps += 1
        self._last_good_step = self._step
        return decoded.reading

    def write(self, command: MotorCommand) -> None:
        ser = self._require_open()
        values = np.asarray(command.values, dtype=float)
        bad = [MOTOR_NAMES[i] for i in np.flatnonzero(~np.isfinite(values))]
        if bad:
            raise DriverError(f"non-finite motor command for {', '.join(bad)}: refusing to send it")
        self._send(ser, self.codec.encode_motors(values))

    def stop(self) -> None:
        """Hold: the servos keep the last frame (the loop has parked the legs before calling this)."""

    def close(self) -> None:
        ser, self._serial = self._serial, None
        if ser is None:
            return
        try:
            park = self._park_frame()
            if park is not None:
                with contextlib.suppress(DriverError):  # the link is gone: nothing reaches the servos
                    self._send(ser, park)
        finally:
            with contextlib.suppress(*PORT_ERRORS):
                ser.close()

    # ----------------------------------------------------------------- diagnostics

    def diagnostics(self) -> dict[str, Any]:
        """Counters and flags for the log (the :meth:`Driver.diagnostics` contract): steps, failures,
        bytes, and channels flagged on the last read.

        ``flags`` maps a channel name (``foot_contact.R1``, ``current``) to ``out_of_range`` (read as
        NaN) or ``stuck`` (same raw byte for the wiring's ``stuck_steps`` reads).
        """
        return {
            "port": self.port,
            "wiring": self.config.wiring,
            "steps": self._step + 1,
            "good_steps": self._good_steps,
            "failed_steps": self._failed_steps,
            "consecutive_failures": self._consecutive,
            "last_good_step": self._last_good_step,
            "timeouts": self._timeouts,
            "resyncs": self._resyncs,
            "bytes_sent": self._bytes_sent,
            "bytes_seen": self._decoder.bytes_seen,
            "bytes_discarded": self._decoder.bytes_discarded,
            "last_error": self._last_error,
            "flags": dict(self._flags),
        }

    # ----------------------------------------------------------------- internals

    def _require_open(self) -> serial.SerialBase:
        if self._serial is None:
            if self._lost:
                raise MBoardLinkLost(self._last_error or f"the MBoard link on {self.port} is lost")
            raise DriverError(f"the MBoard port {self.port} is not open (call open() first)")
        return self._serial

    def _read_reply(self, ser: serial.SerialBase) -> bytes | None:
        """Assemble this step's reply; None on timeout. See :class:`ReplyDecoder` for the rule."""
        decoder = self._decoder
        decoder.reset()
        deadline = time.monotonic() + self.config.reply_timeout_s
        decoder.feed(ser.read(REPLY_LEN))
        if decoder.clean and not ser.in_waiting:
            return decoder.accept()
        while True:
            if time.monotonic() >= deadline:
                return self._last_look(ser)  # also ends a babbling line that never goes quiet
            if decoder.candidate() is not None:
                time.sleep(self.config.resync_quiet_s)
                waiting = ser.in_waiting
                if not waiting:
                    self._resyncs += 1
                    return decoder.accept()
                decoder.feed(ser.read(waiting))
                continue
            waiting = ser.in_waiting
            if waiting:
                decoder.feed(ser.read(waiting))
            else:
                time.sleep(POLL_S)

    def _last_look(self, ser: serial.SerialBase) -> bytes | None:
        """At the deadline: the reply if exactly one arrived by now, else None (a timeout).

        A reply that came while this thread was not running (a loaded machine, a stopped and continued
        process) is not late: the deadline passed in our absence, not on the line.
        """
        decoder = self._decoder
        waiting = ser.in_waiting
        if waiting:
            decoder.feed(ser.read(waiting))
        return decoder.accept() if decoder.clean else None

    def _send(self, ser: serial.SerialBase, frame: bytes) -> None:
        try:
            if self.config.wait_before_motor_s:
                time.sleep(self.config.wait_before_motor_s)
            ser.write(frame)
            self._bytes_sent += len(frame)
            self._last_frame = frame
            if self.config.wait_after_motor_s:
                time.sleep(self.config.wait_after_motor_s)
        except serial.SerialTimeoutException:
            self._fail("the motor frame could not be written in time")
        except PORT_ERRORS as exc:
            raise self._link_lost(f"the port failed ({exc})") from None

    def _park_frame(self) -> bytes | None:
        if self.config.park_pose is not None:
            return self.codec.encode_motors(np.array(self.config.park_pose))
        return self._last_frame

    def _link_state(self) -> str:
        """Where the link stands, for messages: last good step and bytes both ways."""
        last = {None: "none", -1: "the first contact"}.get(self._last_good_step, self._last_good_step)
        return f"last good step {last}, {self._decoder.bytes_seen} bytes received, {self._bytes_sent} sent"

    def _fail(self, what: str) -> SensorReading:
        """Count a failed step and raise its DriverFault (the loop decides when too many end the run)."""
        self._failed_steps += 1
        self._consecutive += 1
        self._last_fault_what = what
        message = (
            f"MBoard on {self.port}, step {self._step}: {what}; {self._link_state()}. Check the cable, "
            "the board's power and the baud rate."
        )
        self._last_error = message
        raise DriverFault(message)

    def _link_lost(self, what: str) -> MBoardLinkLost:
        """The error that ends the run at once: the port failed; it is closed (nothing can reach it)."""
        message = (
            f"lost the MBoard on {self.port} at step {self._step}: {what}; {self._link_state()}. Check the "
            "cable (USB unplugged?), the board's power, and `amosctl find-port`."
        )
        self._last_error = message
        self._lost = True
        ser, self._serial = self._serial, None
        if ser is not None:
            with contextlib.suppress(*PORT_ERRORS):
                ser.close()
        return MBoardLinkLost(message)
