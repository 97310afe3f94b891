"""The MBoard commands: ``find-port``, ``mboard-check`` (first contact with a real board) and
``mboard-sim`` (the virtual board on a pseudo-terminal, driven by the MuJoCo simulator)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.markup import escape

from amosctl.commands.options import allow_port_url_option, body_option
from amosctl.errors import AmosError, ConfigError

if TYPE_CHECKING:
    from amosctl.drivers.mboard import MBoardConfig
    from amosctl.drivers.pty_device import FaultPlan

WIRING_HELP = "Wiring table: amos2-v2 (short v2), amos2-v1 (v1), or a path to a wiring TOML file."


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


FAULT_OPTIONS = {
    "drop_p": "--drop",
    "garbage_p": "--garbage",
    "corrupt_p": "--corrupt",
    "delay_s": "--delay",
    "delay_p": "--delay-p",
    "mute_after": "--mute-after",
    "close_after": "--close-after",
    "wire_time": "--wire-time",
    "seed": "--seed",
}
"""The command-line option of each FaultPlan field (``mboard-sim`` and ``bus-sim`` take the same ones)."""


def fault_plan(**values: Any) -> FaultPlan:
    """The FaultPlan of a virtual device's fault options (field -> value); a bad value names its option."""
    from amosctl.drivers.pty_device import FaultPlan
    from amosctl.tomlconfig import validate

    try:
        return validate(FaultPlan, values)
    except ConfigError as exc:
        if exc.field not in FAULT_OPTIONS:
            raise
        raise _option_error(exc, FAULT_OPTIONS[exc.field]) from None


def _option_error(exc: ConfigError, option: str) -> ConfigError:
    """``exc``, about a config field, restated for the command-line ``option`` that gave the value."""
    return ConfigError(exc.reason, field=option, allowed=exc.allowed)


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
    allow_port_url: bool = allow_port_url_option(),
) -> None:
    """Send one sensor request and print the decoded channels, raw and scaled. Sends no motor frame."""
    from rich.console import Console
    from rich.table import Table

    from amosctl.app.mboard import BoardCheckRequest, check_board

    try:
        result = check_board(BoardCheckRequest(port, wiring, profile, timeout_s, allow_port_url))
    except ConfigError as exc:
        if exc.field != "mboard.reply_timeout_s":
            raise
        raise _option_error(exc, "--timeout") from None
    if json_out:
        typer.echo(json.dumps(result.as_dict(), indent=2))
        return
    console = Console()
    console.print(
        escape(
            f"MBoard {result.revision} ({result.wiring}) on {result.port}: "
            f"reply in {result.round_trip_ms:.1f} ms"
        )
    )
    table = Table("channel", "name", "raw", "value", "unit", "flag")
    for c in result.channels:
        value = _cell(c.value, wired=c.name is not None)
        table.add_row(str(c.channel), escape(c.name or "-"), str(c.raw), value, c.unit or "", c.flag or "")
    console.print(table)


def _cell(value: float | None, wired: bool) -> str:
    """A decoded value for the table: three decimals, NaN for a wired channel without a value."""
    if value is not None:
        return f"{value:.3f}"
    return "NaN" if wired else ""


def mboard_sim(
    world: str = typer.Option("flat", "--world", help="Simulator world: a name from worlds/ or a path."),
    wiring: str | None = typer.Option(None, "--wiring", "-w", help=WIRING_HELP + " Default amos2-v2."),
    profile: str | None = typer.Option(
        None, "--profile", help="Take the wiring from this profile's \\[mboard] section."
    ),
    body: str | None = body_option(),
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
    force: bool = typer.Option(
        False, "--force", help="Replace --record/--summary-json even if amosctl did not write them."
    ),
) -> None:
    """Run a virtual MBoard on a pseudo-terminal, answering the real byte protocol from the simulator.

    Prints the pty's path; point the driver at it (`amosctl run --driver mboard --port /dev/pts/N`).
    Each motor frame advances the simulation one control step. Runs until Ctrl-C (or a fault option
    closes the port), then prints a summary with the simulator's ground truth (distance walked).
    """
    from amosctl.app.mboard import VirtualBoardRequest, serve_virtual_board
    from amosctl.app.virtual_device import stop_on_signals

    faults = fault_plan(drop_p=drop, garbage_p=garbage, corrupt_p=corrupt, delay_s=delay, delay_p=delay_p,
                        mute_after=mute_after, close_after=close_after, wire_time=wire_time,
                        seed=seed)  # fmt: skip

    def ready(path: str, config: MBoardConfig) -> None:
        typer.echo(f"virtual MBoard ({config.wiring}, world {world}) on {path}  (Ctrl-C to stop)")
        sys.stdout.flush()

    request = VirtualBoardRequest(world, wiring, profile, faults, record, summary_json, force, body)
    with stop_on_signals() as should_stop:
        summary = serve_virtual_board(request, should_stop=should_stop, on_ready=ready)
    data = summary.as_dict()
    if json_out:
        typer.echo(json.dumps(data))
    else:
        typer.echo(
            f"served {data['requests']} sensor requests ({data['dropped']} dropped) and "
            f"{data['motor_frames']} motor frames; the robot walked {summary.forward_m:.3f} m "
            f"forward{' and fell' if summary.fell else ''}"
        )
    if summary.error:
        raise AmosError(f"the simulated body failed: {summary.error}")
    if summary.write_errors:
        raise AmosError("; ".join(summary.write_errors))


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("find-port")(find_port)
    app.command("mboard-check")(mboard_check)
    app.command("mboard-sim")(mboard_sim)
