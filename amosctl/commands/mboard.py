"""The MBoard commands: ``find-port``, ``mboard-check`` (first contact with a real board) and
``mboard-sim`` (the virtual board on a pseudo-terminal, driven by the MuJoCo simulator)."""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path
from typing import Any

import typer

WIRING_HELP = "Wiring table: amos2-v2 (short v2), amos2-v1 (v1), or a path to a wiring TOML file."


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _latency_timer_ms(device: str) -> int | None:
    """The USB-serial latency timer (FTDI and friends) from sysfs, where Linux exposes it."""
    path = Path("/sys/bus/usb-serial/devices") / Path(device).name / "latency_timer"
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


def find_port(json_out: bool = typer.Option(False, "--json", help="Print one JSON list.")) -> None:
    """List the serial ports pyserial can see, with what it can tell about each."""
    from rich.console import Console
    from rich.table import Table
    from serial.tools import list_ports

    ports: list[dict[str, Any]] = []
    for p in sorted(list_ports.comports(), key=lambda p: p.device):
        ports.append(
            {
                "device": p.device,
                "description": p.description if p.description != "n/a" else None,
                "manufacturer": p.manufacturer,
                "product": p.product,
                "serial_number": p.serial_number,
                "vid": f"{p.vid:04x}" if p.vid is not None else None,
                "pid": f"{p.pid:04x}" if p.pid is not None else None,
                "location": p.location,
                "hwid": p.hwid if p.hwid != "n/a" else None,
                "latency_timer_ms": _latency_timer_ms(p.device),
            }
        )
    if json_out:
        typer.echo(json.dumps(ports, indent=2))
        return
    console = Console()
    if not ports:
        console.print("no serial ports found (is the USB-serial adapter plugged in?)")
        return
    columns = ("device", "description", "manufacturer", "vid", "pid", "serial_number", "latency_timer_ms")
    table = Table(*columns)
    for p in ports:
        table.add_row(*[str(p[k]) if p[k] is not None else "-" for k in columns])
    console.print(table)
    if any((p["latency_timer_ms"] or 0) > 4 for p in ports):
        console.print(
            "note: a USB latency timer above a few ms delays every sensor reply; lower it with "
            "`echo 1 > /sys/bus/usb-serial/devices/<ttyUSBn>/latency_timer`."
        )


def _board_config(
    profile: str | None, wiring: str | None, port: str | None, updates: dict[str, Any], need_port: bool
) -> tuple[Any, str | None]:
    """The MBoard config from ``--profile`` (its ``[mboard]``) or ``--wiring``, with ``updates`` from
    other options applied and validated; and the port (``--port`` first, else the profile's)."""
    from amosctl.drivers.mboard import MBoardConfig, load_mboard_config
    from amosctl.errors import ConfigError
    from amosctl.tomlconfig import validate

    if profile is not None and wiring is not None:
        raise ConfigError("give --profile or --wiring, not both", field="--wiring")
    if profile is not None:
        from amosctl.profile import load_profile

        loaded = load_profile(profile)
        data = {**loaded.profile.mboard.model_dump(), **updates}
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


def mboard_check(
    port: str | None = typer.Option(
        None, "--port", "-p", help="Serial device or pyserial URL of the MBoard (default: the profile's)."
    ),
    wiring: str | None = typer.Option(None, "--wiring", "-w", help=WIRING_HELP + " Default amos2-v2."),
    profile: str | None = typer.Option(
        None, "--profile", help="Take the wiring (and port) from this profile's \\[mboard] section."
    ),
    timeout_s: float = typer.Option(0.2, "--timeout", help="Wait for the reply at most this long (s)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Send one sensor request and print the decoded channels, raw and scaled. Sends no motor frame."""
    from rich.console import Console
    from rich.table import Table

    from amosctl.drivers.mboard import MBoardDriver
    from amosctl.errors import ConfigError

    try:
        config, port = _board_config(profile, wiring, port, {"reply_timeout_s": timeout_s}, need_port=True)
    except ConfigError as exc:
        if exc.field != "mboard.reply_timeout_s":
            raise
        message = exc.message.split(": ", 1)[-1].split(" (allowed")[0]
        raise ConfigError(message, field="--timeout", allowed=exc.allowed) from None
    driver = MBoardDriver(config, port=port)
    with driver:
        driver.open()
        t0 = time.perf_counter()
        driver.start()  # one request; a clear DriverError if nothing answers
        round_trip_ms = (time.perf_counter() - t0) * 1000.0
        reply = driver.last_reply
        flags = driver.diagnostics()["flags"]
    assert reply is not None  # start() succeeded, so a reply was decoded
    names = driver.codec.channel_names()
    values = _values_by_name(reply.reading)
    units = {"current": "A", "inclinometer.roll": "deg", "inclinometer.pitch": "deg"}
    channels = []
    for ch in range(1, 33):
        name = names.get(ch)
        key = name.split(" ")[0] if name else None
        value = values.get(key) if key else None
        channels.append(
            {
                "channel": ch,
                "name": name,
                "raw": int(reply.raw[ch - 1]),
                "value": _finite_or_none(value) if value is not None else None,
                "unit": units.get(key, "0..1") if key else None,
                "flag": flags.get(key) if key else None,
            }
        )
    result = {
        "port": port,
        "wiring": config.wiring,
        "revision": config.revision,
        "round_trip_ms": round_trip_ms,
        "channels": channels,
    }
    if json_out:
        typer.echo(json.dumps(result, indent=2))
        return
    console = Console()
    console.print(f"MBoard {config.revision} ({config.wiring}) on {port}: reply in {round_trip_ms:.1f} ms")
    table = Table("channel", "name", "raw", "value", "unit", "flag")
    for c in channels:
        value = _cell(c["value"], wired=c["name"] is not None)
        row = (str(c["channel"]), c["name"] or "-", str(c["raw"]), value, c["unit"] or "", c["flag"] or "")
        table.add_row(*row)
    console.print(table)


def _cell(value: float | None, wired: bool) -> str:
    """A decoded value for the table: three decimals, NaN for a wired channel without a value."""
    if value is not None:
        return f"{value:.3f}"
    return "NaN" if wired else ""


def _values_by_name(reading: Any) -> dict[str, float]:
    from amosctl.robot import LEG_NAMES, LIGHT_NAMES, US_NAMES

    out: dict[str, float] = {}
    for i, leg in enumerate(LEG_NAMES):
        out[f"foot_contact.{leg}"] = float(reading.foot_contact[i])
        out[f"ir.{leg}"] = float(reading.ir[i])
    for i, n in enumerate(US_NAMES):
        out[f"ultrasonic.{n}"] = float(reading.ultrasonic[i])
    for i, n in enumerate(LIGHT_NAMES):
        out[f"light.{n}"] = float(reading.light[i])
    out["current"] = float(reading.current_a)
    out["inclinometer.roll"] = float(reading.inclinometer_deg[0])
    out["inclinometer.pitch"] = float(reading.inclinometer_deg[1])
    return out


def _reading_json(reading: Any) -> dict[str, Any]:
    def arr(a: Any) -> list[float | None]:
        return [_finite_or_none(float(v)) for v in a]

    return {
        "foot_contact": arr(reading.foot_contact),
        "ultrasonic": arr(reading.ultrasonic),
        "ir": arr(reading.ir),
        "light": arr(reading.light),
        "current_a": _finite_or_none(float(reading.current_a)),
        "inclinometer_deg": arr(reading.inclinometer_deg),
    }


def mboard_sim(
    world: str = typer.Option("flat", "--world", help="Simulator world: a name from worlds/ or a path."),
    wiring: str | None = typer.Option(None, "--wiring", "-w", help=WIRING_HELP + " Default amos2-v2."),
    profile: str | None = typer.Option(
        None, "--profile", help="Take the wiring from this profile's \\[mboard] section."
    ),
    drop: float = typer.Option(0.0, "--drop", help="Chance that a sensor request gets no reply."),
    garbage: float = typer.Option(0.0, "--garbage", help="Chance of 1..40 random bytes before a reply."),
    corrupt: float = typer.Option(0.0, "--corrupt", help="Chance that one data byte of a reply is garbled."),
    delay: float = typer.Option(0.0, "--delay", help="Extra wait before a reply (s)."),
    delay_p: float = typer.Option(1.0, "--delay-p", help="Chance that a reply gets the --delay wait."),
    mute_after: int | None = typer.Option(None, "--mute-after", help="Stop answering after N replies."),
    close_after: int | None = typer.Option(
        None, "--close-after", help="Close the port (as if unplugged) after N motor frames."
    ),
    wire_time: bool = typer.Option(
        False, "--wire-time", help="Pace replies as a real 57.6 kb/s line (a pty has no baud pacing)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the fault dice and the simulator."),
    record: Path | None = typer.Option(
        None, "--record", help="Write every reply's simulated sensor values to this JSON-lines file."
    ),
    summary_json: Path | None = typer.Option(None, "--summary-json", help="Also write the summary here."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object on exit."),
) -> None:
    """Run a virtual MBoard on a pseudo-terminal, answering the real byte protocol from the simulator.

    Prints the pty's path; point the driver at it (`amosctl run --driver mboard --port /dev/pts/N`).
    Each motor frame advances the simulation one control step. Runs until Ctrl-C (or a fault option
    closes the port), then prints a summary with the simulator's ground truth (distance walked).
    """
    from amosctl.drivers.mboard import FaultPlan, VirtualMBoard
    from amosctl.drivers.sim import SimDriver
    from amosctl.errors import AmosError, ConfigError
    from amosctl.tomlconfig import validate

    config, _ = _board_config(profile, wiring, None, {}, need_port=False)
    options = {
        "drop_p": ("--drop", drop),
        "garbage_p": ("--garbage", garbage),
        "corrupt_p": ("--corrupt", corrupt),
        "delay_s": ("--delay", delay),
        "delay_p": ("--delay-p", delay_p),
        "mute_after": ("--mute-after", mute_after),
        "close_after": ("--close-after", close_after),
        "wire_time": ("--wire-time", wire_time),
        "seed": ("--seed", seed),
    }
    try:
        faults = validate(FaultPlan, {key: value for key, (_, value) in options.items()})
    except ConfigError as exc:
        option = options.get(exc.field or "", (exc.field,))[0]
        message = exc.message.split(": ", 1)[-1].split(" (allowed")[0]
        raise ConfigError(message, field=option, allowed=exc.allowed) from None
    stop = {"now": False}

    def _stop(signum: int, frame: object) -> None:
        stop["now"] = True

    try:
        record_file = record.open("w", encoding="utf-8") if record else None
    except OSError as exc:
        raise ConfigError(f"cannot write the record file: {exc.strerror}", field="--record") from None
    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}

    def on_reply(index: int, reading: Any, frame: bytes | None) -> None:
        if record_file is not None:
            line = {"request": index, "sent": frame is not None, **_reading_json(reading)}
            record_file.write(json.dumps(line) + "\n")

    body = SimDriver(world=world, seed=seed)
    board = VirtualMBoard(body, config, faults, on_reply=on_reply)
    try:
        body.open()
        body.start()
        path = board.open()
        typer.echo(f"virtual MBoard ({config.wiring}, world {world}) on {path}  (Ctrl-C to stop)")
        sys.stdout.flush()
        board.serve(lambda: stop["now"])
        board.close()
        summary = board.summary()  # while the body is open: it holds the ground truth
    finally:
        board.close()
        body.close()
        if record_file is not None:
            record_file.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    summary["world"] = world
    if summary_json is not None:
        try:
            summary_json.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        except OSError as exc:
            raise AmosError(f"cannot write {summary_json}: {exc.strerror}") from None
    if json_out:
        typer.echo(json.dumps(summary))
    else:
        typer.echo(
            f"served {summary['requests']} sensor requests ({summary['dropped']} dropped) and "
            f"{summary['motor_frames']} motor frames; the robot walked {summary.get('forward_m', 0.0):.3f} m "
            f"forward{' and fell' if summary.get('fell') else ''}"
        )
    if summary["error"]:
        raise AmosError(f"the simulated body failed: {summary['error']}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("find-port")(find_port)
    app.command("mboard-check")(mboard_check)
    app.command("mboard-sim")(mboard_sim)
