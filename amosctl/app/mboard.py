"""The MBoard's use cases: first contact with a real board, and a virtual board on a pseudo-terminal.

The use cases behind ``mboard-check`` (one sensor request, every channel decoded; no motor frame is
sent) and ``mboard-sim`` (:class:`~amosctl.drivers.mboard.VirtualMBoard` answering the real byte
protocol from the MuJoCo simulator until told to stop).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from amosctl.errors import AmosError, ConfigError
from amosctl.jsonable import finite_or_none

if TYPE_CHECKING:
    from amosctl.body import Body
    from amosctl.drivers.mboard import FaultPlan, MBoardConfig
    from amosctl.robot import SensorReading


def board_config(
    *,
    profile: str | None = None,
    wiring: str | None = None,
    port: str | None = None,
    updates: dict[str, Any] | None = None,
    need_port: bool = False,
) -> tuple[MBoardConfig, str | None]:
    """The MBoard config from a profile (its ``[mboard]``) or a wiring name, with ``updates`` applied and
    validated (errors name ``mboard.<key>``); and the port (``port`` first, else the profile's)."""
    from amosctl.drivers.mboard import MBoardConfig, load_mboard_config
    from amosctl.tomlconfig import validate

    if profile is not None and wiring is not None:
        raise ConfigError("give --profile or --wiring, not both", field="--wiring")
    if profile is not None:
        from amosctl.profile import load_profile

        loaded = load_profile(profile)
        data = {**loaded.profile.mboard.model_dump(), **(updates or {})}
        config = validate(MBoardConfig, data, file=loaded.path, prefix="mboard")
    else:
        config = load_mboard_config(updates, wiring=wiring or "amos2-v2")
    port = port or config.port
    if need_port and not port:
        raise ConfigError(
            "no serial port: pass --port (see `amosctl find-port`) or a --profile whose [mboard] sets port",
            field="--port",
        )
    return config, port


# ---------------------------------------------------------------------------------------- board check


@dataclass(frozen=True, slots=True)
class BoardCheckRequest:
    """Which board to ask: a port (else the profile's) and a wiring (or a profile's ``[mboard]``)."""

    port: str | None = None
    wiring: str | None = None
    """A shipped wiring name or a wiring TOML path; None with no profile: amos2-v2."""
    profile: str | None = None
    timeout_s: float = 0.2
    """Longest wait for the reply (``mboard.reply_timeout_s``)."""
    allow_port_url: bool = False
    """Let the port be any pyserial URL, not only a device path or loop:// (docs/limits.md#serial-ports)."""


@dataclass(frozen=True, slots=True)
class ChannelValue:
    """One reply byte: the sensor wired to it (None: not wired), raw and decoded, and its flag."""

    channel: int
    name: str | None
    raw: int
    value: float | None
    """The decoded value; None when the channel is not wired or its value is NaN."""
    unit: str | None
    flag: str | None
    """``out_of_range`` or ``stuck``, as the driver flags it; None when the value is plausible."""


@dataclass(frozen=True, slots=True)
class BoardCheck:
    """One sensor reply of a real board, every channel decoded."""

    port: str
    wiring: str
    revision: str
    round_trip_ms: float
    channels: tuple[ChannelValue, ...]

    def as_dict(self) -> dict[str, Any]:
        """The result as ``mboard-check --json`` prints it."""
        return {
            "port": self.port,
            "wiring": self.wiring,
            "revision": self.revision,
            "round_trip_ms": self.round_trip_ms,
            "channels": [asdict(c) for c in self.channels],
        }


def check_board(request: BoardCheckRequest) -> BoardCheck:
    """Send one sensor request and decode the reply. Sends no motor frame.

    Raises ConfigError for a bad wiring, profile or timeout (``mboard.reply_timeout_s``), DriverError
    when the port cannot be opened or nothing answers."""
    from amosctl.drivers.mboard import MBoardDriver
    from amosctl.drivers.mboard.wiring import N_CHANNELS

    config, port = board_config(
        profile=request.profile,
        wiring=request.wiring,
        port=request.port,
        updates={"reply_timeout_s": request.timeout_s},
        need_port=True,
    )
    assert port is not None  # need_port
    driver = MBoardDriver(config, port=port, allow_port_url=request.allow_port_url)
    with driver:
        driver.open()
        t0 = time.perf_counter()
        driver.start()  # one request; a clear DriverError if nothing answers
        round_trip_ms = (time.perf_counter() - t0) * 1000.0
        reply = driver.last_reply
        flags = driver.diagnostics()["flags"]
    assert reply is not None  # start() succeeded, so a reply was decoded
    names = driver.codec.channel_names()
    wired = driver.codec.wired_channels()
    channels = []
    for number in range(1, N_CHANNELS + 1):
        sensor = wired.get(number)
        channels.append(
            ChannelValue(
                channel=number,
                name=names.get(number),
                raw=int(reply.raw[number - 1]),
                value=finite_or_none(sensor.value(reply.reading)) if sensor else None,
                unit=sensor.unit if sensor else None,
                flag=flags.get(sensor.name) if sensor else None,
            )
        )
    return BoardCheck(port, config.wiring, config.revision, round_trip_ms, tuple(channels))


# -------------------------------------------------------------------------------------- virtual board


@dataclass(frozen=True, slots=True)
class VirtualBoardRequest:
    """The simulated body behind the virtual board, its wiring, the faults to inject, and a record file."""

    world: str = "flat"
    wiring: str | None = None
    profile: str | None = None
    """Take the wiring from this profile's ``[mboard]`` section (not with ``wiring``)."""
    faults: FaultPlan | None = None
    """None: no faults, seed 0 (the plan's seed also seeds the simulator)."""
    record: Path | None = None
    """Write every reply's simulated sensor values here, one JSON line per sensor request."""
    summary_json: Path | None = None
    """Also write the summary (:meth:`VirtualBoardSummary.as_dict`) here when the board stops."""
    force: bool = False
    """Replace an existing ``record`` or ``summary_json`` even when amosctl did not write it."""
    body: str | None = None
    """The simulated body (name or path, bodies/*.toml); None: the profile's ``[run] body``, else amos2.
    It needs an ``[mboard]`` section, whose wiring is the default one."""


def virtual_board_body(request: VirtualBoardRequest) -> Body:
    """The body behind the virtual board; one without ``[mboard]`` is refused (an MBoard does not drive
    it)."""
    from amosctl.body import DEFAULT_BODY, load_body

    name = request.body
    if name is None and request.profile is not None:
        from amosctl.profile import load_profile

        name = load_profile(request.profile).profile.run.body
    body = load_body(name or DEFAULT_BODY)
    if body.mboard is None:
        raise ConfigError(
            f"body {body.name!r} has no [mboard] section: an MBoard does not drive it",
            field="--body",
            allowed="a body with [mboard] (amos2); bus-sim serves a servo-bus body",
        )
    return body


@dataclass(frozen=True, slots=True)
class VirtualBoardSummary:
    """What the virtual board served (:meth:`VirtualMBoard.summary`: counts, bytes skipped, faults) and
    the simulator's ground truth of the walk."""

    board: dict[str, Any]
    world: str
    write_errors: tuple[str, ...] = ()
    """Why the record or the summary file could not be written (the board itself is unaffected)."""
    body: str = "amos2"
    """The name of the simulated body."""

    @property
    def error(self) -> str | None:
        """Why the simulated body failed; None if it did not."""
        error: str | None = self.board["error"]
        return error

    @property
    def forward_m(self) -> float:
        """Forward distance walked (m) by the ground truth; 0 without one."""
        return float(self.board.get("forward_m", 0.0))

    @property
    def fell(self) -> bool:
        return bool(self.board.get("fell", False))

    def as_dict(self) -> dict[str, Any]:
        """The summary as ``mboard-sim --json`` prints it."""
        return {**self.board, "world": self.world, "body": self.body}


def reading_json(reading: SensorReading) -> dict[str, Any]:
    """The sensor values of a reading as JSON (NaN as null), one key per SensorReading field."""
    import numpy as np

    from amosctl.drivers.mboard.channels import READING_FIELDS

    out: dict[str, Any] = {}
    for name in READING_FIELDS:
        value = getattr(reading, name)
        if np.ndim(value):
            out[name] = [finite_or_none(float(v)) for v in value]
        else:
            out[name] = finite_or_none(float(value))
    return out


def serve_virtual_board(
    request: VirtualBoardRequest,
    *,
    should_stop: Callable[[], bool],
    on_ready: Callable[[str, MBoardConfig], None] | None = None,
) -> VirtualBoardSummary:
    """Run a virtual MBoard on a pseudo-terminal, answering the real byte protocol from the simulator,
    until ``should_stop()`` is true or a fault closes the port.

    ``on_ready(pty_path, config)`` is called once the pty exists (point a driver at it). Each motor
    frame advances the simulation one control step. A failed simulated body ends the board and is
    reported in :attr:`VirtualBoardSummary.error`, not raised."""
    from amosctl.app.virtual_device import serve_on_pty
    from amosctl.drivers.mboard import FaultPlan, VirtualMBoard
    from amosctl.drivers.sim import SimDriver

    sim_body = virtual_board_body(request)
    assert sim_body.mboard is not None  # checked above
    wiring = request.wiring if request.profile is not None else request.wiring or sim_body.mboard.wiring
    config, _ = board_config(profile=request.profile, wiring=wiring)
    faults = request.faults or FaultPlan()
    record = _open_record(request)
    record_file = record.file if record is not None else None

    def on_reply(index: int, reading: SensorReading, frame: bytes | None) -> None:
        if record_file is not None:
            line = {"request": index, "sent": frame is not None, **reading_json(reading)}
            record_file.write(json.dumps(line) + "\n")

    body = SimDriver(world=request.world, seed=faults.seed, body=sim_body)
    board = VirtualMBoard(body, config, faults, on_reply=on_reply)
    try:
        summary = serve_on_pty(board, body, should_stop, on_ready and (lambda path: on_ready(path, config)))
    finally:
        errors = [e for e in [record.finish() if record is not None else None] if e]
    if request.summary_json is not None:
        errors += _write_summary(request, {**summary, "world": request.world, "body": sim_body.name})
    return VirtualBoardSummary(summary, request.world, tuple(errors), sim_body.name)


@dataclass(slots=True)
class _Record:
    """The record file while the board runs: an exclusive temporary file renamed onto ``target`` when
    the board stops, so an existing file is never half overwritten (amosctl.outputs)."""

    target: Path
    tmp: Path
    identity: tuple[int, int]
    file: Any

    def finish(self) -> str | None:
        """Close and rename the record; why that failed (the lines stay in the temporary file)."""
        from amosctl.outputs import replace_atomically

        try:
            self.file.close()
            replace_atomically(self.tmp, self.target, expected_inode=self.identity)
        except (OSError, AmosError) as exc:
            why = exc.message if isinstance(exc, AmosError) else (exc.strerror or str(exc))
            return f"--record {self.target}: cannot write ({why}); what was recorded is in {self.tmp}"
        return None


def _open_record(request: VirtualBoardRequest) -> _Record | None:
    """Check ``record`` and ``summary_json`` before the board starts and open the record's temporary file."""
    from amosctl.outputs import BOARD_RECORD, BOARD_SUMMARY, check_outputs, exclusive_temp, inode_of

    check_outputs(
        [(request.record, BOARD_RECORD, "--record"), (request.summary_json, BOARD_SUMMARY, "--summary-json")],
        force=request.force,
    )
    if request.record is None:
        return None
    try:
        fd, tmp = exclusive_temp(request.record)
    except OSError as exc:
        raise ConfigError(f"cannot write the record file: {exc.strerror}", field="--record") from None
    identity = inode_of(fd)
    return _Record(request.record, tmp, identity, open(fd, "w", encoding="utf-8"))


def _write_summary(request: VirtualBoardRequest, data: dict[str, Any]) -> list[str]:
    """Write the summary JSON; the error, if any (the summary is printed anyway)."""
    from amosctl.outputs import BOARD_SUMMARY, write_output

    assert request.summary_json is not None
    text = json.dumps(data, indent=2) + "\n"
    try:
        write_output(request.summary_json, text.encode("utf-8"), BOARD_SUMMARY, force=request.force,
                     option="--summary-json", make_parents=False)  # fmt: skip
    except AmosError as exc:
        return [f"--summary-json: {exc.message}"]
    return []
