"""The servo-bus commands: ``bus-sim`` (a virtual Dynamixel/Feetech bus on a pty, driven by the simulator),
``bus-scan`` (which servos answer) and ``calibrate-joints`` (zero ticks and directions into a body file).

The work is in :mod:`amosctl.app.bus`; the prompts of calibrate-joints live here, never in a driver.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.markup import escape

from amosctl.commands.options import allow_port_url_option
from amosctl.errors import AmosError, ConfigError

if TYPE_CHECKING:
    from amosctl.app.bus import JointPrompt, Reply
    from amosctl.body import BusSpec

PROTOCOL_HELP = "dynamixel1 (Protocol 1.0), dynamixel2 (Protocol 2.0) or feetech (STS/SCS)."
BUS_BODY_HELP = "Body name or file with a \\[bus] section (e.g. phantomx, ./mine.toml)."


def bus_sim(
    body: str | None = typer.Option(None, "--body", help=BUS_BODY_HELP + " Default: amos2 (has none)."),
    protocol: str | None = typer.Option(None, "--protocol", help=PROTOCOL_HELP + " Default: the body's."),
    world: str = typer.Option("flat", "--world", help="Simulator world: a name from worlds/ or a path."),
    drop: float = typer.Option(0.0, "--drop", help="Chance that a status packet is not sent."),
    garbage: float = typer.Option(0.0, "--garbage", help="Chance of 1..40 random bytes before a status."),
    corrupt: float = typer.Option(0.0, "--corrupt", help="Chance that one byte of a status is garbled."),
    delay: float = typer.Option(0.0, "--delay", help="Extra wait before a status packet (s)."),
    delay_p: float = typer.Option(1.0, "--delay-p", help="Chance that a status gets the --delay wait."),
    mute_after: int | None = typer.Option(None, "--mute-after", help="Stop answering after N statuses."),
    close_after: int | None = typer.Option(None, "--close-after", help="Close the port after N sync writes."),
    wire_time: bool = typer.Option(False, "--wire-time", help="Pace as a real line at the bus's baud rate."),
    seed: int = typer.Option(0, "--seed", help="Seed of the fault dice and the simulator."),
    summary_json: Path | None = typer.Option(None, "--summary-json", help="Also write the summary here."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object on exit."),
    force: bool = typer.Option(
        False, "--force", help="Replace --summary-json even if amosctl did not write it."
    ),
) -> None:
    """Run a virtual servo bus on a pseudo-terminal, answering the real Dynamixel or Feetech bytes from
    the simulated body.

    Prints the pty's path; point the driver at it (`amosctl run --driver dynamixel --body B --port
    /dev/pts/N`). Each sync write of goal positions advances the simulation one control step. Runs until
    Ctrl-C (or a fault option closes the port), then prints a summary with the distance walked.
    """
    from amosctl.app.bus import BusSimRequest, serve_virtual_bus
    from amosctl.app.virtual_device import stop_on_signals
    from amosctl.commands.mboard import fault_plan

    faults = fault_plan(drop_p=drop, garbage_p=garbage, corrupt_p=corrupt, delay_s=delay, delay_p=delay_p,
                        mute_after=mute_after, close_after=close_after, wire_time=wire_time,
                        seed=seed)  # fmt: skip
    if protocol is not None and protocol not in ("dynamixel1", "dynamixel2", "feetech"):
        raise ConfigError(f"unknown protocol {protocol!r}", field="--protocol", allowed=PROTOCOL_HELP)

    def ready(path: str, spec: BusSpec) -> None:
        typer.echo(
            f"virtual {spec.protocol} bus ({len(spec.servos)} x {spec.servo_model}) on {path}"
            "  (Ctrl-C to stop)"
        )
        sys.stdout.flush()

    request = BusSimRequest(body, protocol, world, faults, summary_json=summary_json, force=force)
    with stop_on_signals() as should_stop:
        summary = serve_virtual_bus(request, should_stop=should_stop, on_ready=ready)
    if json_out:
        typer.echo(json.dumps(summary))
    else:
        typer.echo(
            f"answered {summary['replies']} status packets ({summary['dropped']} dropped), "
            f"{summary['sync_writes']} sync writes; the robot walked "
            f"{summary.get('forward_m', 0.0):.3f} m forward"
        )
    if summary["error"]:
        raise AmosError(f"the simulated body failed: {summary['error']}")


def bus_scan(
    port: str = typer.Option(..., "--port", "-p", help="Serial device of the bus adapter."),
    protocol: str = typer.Option("dynamixel1", "--protocol", help=PROTOCOL_HELP),
    baud: int = typer.Option(1_000_000, "--baud", help="Line speed (bit/s)."),
    ids: str = typer.Option("0-252", "--ids", help="ID range to ping, FIRST-LAST."),
    timeout_ms: float = typer.Option(5.0, "--timeout-ms", help="Wait for each ID's answer (ms)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON list."),
    allow_port_url: bool = allow_port_url_option(),
) -> None:
    """Ping every ID on a servo bus and list the servos that answer: ID, model, firmware, voltage, and the
    compliance slope of AX-series servos (CW/CCW; `run` writes the body's `[bus] compliance_slope`)."""
    from rich.console import Console
    from rich.table import Table

    from amosctl.app.bus import ScanRequest, scan_bus, scan_json
    from amosctl.commands.bars import progress_bars

    if protocol not in ("dynamixel1", "dynamixel2", "feetech"):
        raise ConfigError(f"unknown protocol {protocol!r}", field="--protocol", allowed=PROTOCOL_HELP)
    try:
        first, last = (int(v) for v in ids.split("-", 1)) if "-" in ids else (int(ids), int(ids))
    except ValueError:
        raise ConfigError(
            f"not an ID range: {ids!r}", field="--ids", allowed="FIRST-LAST, e.g. 1-18"
        ) from None
    request = ScanRequest(port, protocol, baud, first, last, timeout_ms, allow_port_url)  # type: ignore[arg-type]
    console = Console(stderr=json_out)
    with progress_bars(console, transient=True) as report:
        found = scan_bus(request, on_progress=report)
    if json_out:
        typer.echo(json.dumps(scan_json(found), indent=2))
        return
    if not found:
        console.print(f"no servo answered on {escape(port)} ({protocol}, {baud} bit/s, ids {first}-{last})")
        return
    table = Table("id", "model", "model number", "firmware", "voltage (V)", "compliance slope")
    for s in found:
        voltage = f"{s.voltage_v:.1f}" if s.voltage_v is not None else "-"
        slope = "/".join(str(v) for v in s.compliance_slope) if s.compliance_slope else "-"
        table.add_row(str(s.id), s.model or "?", str(s.model_number), str(s.firmware or "-"), voltage, slope)
    console.print(table)
    console.print(f"{len(found)} servo(s) on {escape(port)} ({protocol}, {baud} bit/s)")


def joint_prompter(ask: Any = input) -> Any:
    """The calibrate-joints callback asking on the terminal: a number jogs by that many ticks, Enter
    records the limit, s skips the joint."""
    from amosctl.app.bus import Jog, Record, Skip

    def prompt(p: JointPrompt) -> Reply:
        side = "the - end (m = -1)" if p.target == "minus" else "the + end (m = +1)"
        while True:
            answer = ask(
                f"{p.label} ({p.motor}) to {side}, {p.deg:.0f} deg; now at tick {p.present_tick} "
                f"(expected about {p.expected_tick}). +N/-N jogs N ticks, Enter records, s skips: "
            ).strip().lower()  # fmt: skip
            if not answer:
                return Record()
            if answer in ("s", "skip"):
                return Skip()
            try:
                return Jog(int(answer))
            except ValueError:
                typer.echo("a signed number of ticks, Enter or s")

    return prompt


def calibrate_joints(
    port: str = typer.Option(..., "--port", "-p", help="Serial device of the bus adapter."),
    body: str = typer.Option(..., "--body", help=BUS_BODY_HELP),
    out: Path | None = typer.Option(
        None, "--out", help="Write the calibrated body here (default: over --body)."
    ),
    motor: list[str] = typer.Option(
        [], "--motor", help="Calibrate only this motor (TR0, R1.TC); repeatable."
    ),
    speed: float = typer.Option(30.0, "--speed", help="How fast a jog moves a joint (deg/s)."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as one JSON object."),
    force: bool = typer.Option(False, "--force", help="Replace the output even if amosctl did not write it."),
    allow_port_url: bool = allow_port_url_option(),
) -> None:
    """Find each joint's zero tick and direction: move it slowly to both ends of its servo range on your
    command, and write them into the body file's \\[bus] section.

    For each joint you jog it (+N/-N ticks) to the end the prompt names and press Enter; the two ends give
    the direction and the tick at 0 deg. Keep the robot lifted: the legs move.
    """
    from amosctl.app.bus import CalibrateJointsRequest
    from amosctl.app.bus import calibrate_joints as run_calibration

    if not 0 < speed <= 180:
        raise ConfigError(f"got {speed}", field="--speed", allowed="0 < deg/s <= 180")
    request = CalibrateJointsRequest(
        port, body, out, tuple(motor), speed, force=force, allow_port_url=allow_port_url
    )
    result = run_calibration(request, joint_prompter())
    if json_out:
        typer.echo(json.dumps(result.as_dict(), indent=2))
        return
    for j in result.joints:
        typer.echo(f"{j.motor} (id {j.id}): direction {j.direction:+d}, zero tick {j.zero_tick} "
                   f"(ends {j.minus_tick}..{j.plus_tick}, mismatch {j.mismatch_deg:.1f} deg)")  # fmt: skip
    typer.echo(f"wrote {result.path}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("bus-sim")(bus_sim)
    app.command("bus-scan")(bus_scan)
    app.command("calibrate-joints")(calibrate_joints)
