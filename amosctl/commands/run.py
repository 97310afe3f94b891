"""``amosctl run``: walk a body with the controller, log every step, print a summary.

Examples::

    amosctl run --profile rough --duration 20              # the simulator, rough world, 20 s
    amosctl run --mission missions/gait-switching.toml     # segments + success criteria
    amosctl run --gait slow_wave --damage R1.FTi=limp@5    # damage a joint 5 s in
    amosctl run --driver mboard --port /dev/ttyUSB0        # the real robot (paced in real time)

Ctrl-C (or SIGTERM) parks the legs, stops the body and finishes the log; a second Ctrl-C aborts the park.
Exit codes: 0 done (also after a clean Ctrl-C), 1 driver fault / watchdog / stall, 2 bad configuration,
3 a mission criterion failed, 130 the park was aborted.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import typer

from amosctl.commands.options import allow_port_url_option, body_option
from amosctl.runtime.controller.config import MI_RANGE_TEXT

if TYPE_CHECKING:
    from rich.console import Console, RenderableType

    from amosctl.runtime.progress import Progress


def summary_table(data: dict[str, Any]) -> RenderableType:
    """The run summary as a key/value table; mission criteria as coloured pass/FAIL rows."""
    from rich.markup import escape

    from amosctl.commands.render import fmt, key_value_table, markup_row

    rows: list[tuple[str, Any]] = []
    for key, value in data.items():
        if key == "timeline":
            rows.append((key, timeline_text(value) if value else None))
            continue
        if key == "segments":
            rows.extend((f"segment {s['index'] + 1} {s['name']}".rstrip(), segment_text(s)) for s in value)
            continue
        if key != "criteria":
            rows.append((key, str(value) if isinstance(value, bool) else value))
            continue
        for c in value:
            mark = "[green]pass[/green]" if c["passed"] else "[red]FAIL[/red]"
            text = escape(f"value {fmt(c['value'])}, target {fmt(c['target'])}")
            rows.append((f"criterion {c['name']}", markup_row(f"{mark}  {text}")))
    return key_value_table("run summary", rows)


def timeline_text(timeline: list[dict[str, Any]]) -> str:
    """The gait/terrain changes in one line: ``0.0 s fast_wave 0.04 loose -> 31.2 s tetrapod 0.06 rough``
    (an arrow between changes; a change without a known terrain shows none)."""
    parts = []
    for e in timeline:
        mi = "-" if e["mi"] is None else f"{e['mi']:.3g}"
        fields = (f"{e['t']:.1f} s", e["gait"], mi, e["terrain"])
        parts.append(" ".join(str(x) for x in fields if x is not None))
    return " → ".join(parts)


def segment_text(s: dict[str, Any]) -> str:
    """One mission segment's result: how it ended, how long, how far, at what cost."""
    from amosctl.commands.render import fmt

    ended = s["ended_by"] or "unfinished"
    if s["end"] is not None and s["reached"] is not None:
        ended += f" ({s['end']} {fmt(s['target'])} {'reached' if s['reached'] else 'not reached'})"
    return (
        f"{ended}, {fmt(s['duration_s'])} s, distance {fmt(s['distance_m'])} m, path {fmt(s['path_m'])} m,"
        f" energy {fmt(s['energy_j'])} J"
    )


def progress_panel(p: Progress) -> RenderableType:
    """The live panel of a running loop: phase, step, gait, distance, reflexes per leg."""
    from rich.table import Table

    from amosctl.robot import LEG_NAMES

    t = Table.grid(padding=(0, 2))
    t.add_column(style="bold")
    t.add_column()
    d = p.drive
    t.add_row("phase", p.phase + (f"  ({p.segment})" if p.segment else ""))
    t.add_row("step", f"{p.step}   body {p.t:7.2f} s   wall {p.wall_s:6.1f} s")
    if d is not None:
        auto = "  auto: " + str(d.terrain) if d.auto else ""
        t.add_row("gait", f"{d.gait}  MI {d.mi:.3f}  {d.direction}{auto}")
    dist = "-" if p.distance_m is None else f"{p.distance_m:.3f} m"
    speed = "-" if p.speed_m_s is None else f"{p.speed_m_s:.3f} m/s"
    power = "-" if p.power_w is None else f"{p.power_w:.1f} W"
    t.add_row("distance", f"{dist}   speed {speed}   power {power}")
    legs = "  ".join(
        f"{leg}:{'S' if s else '.'}{'E' if e else '.'}"
        for leg, s, e in zip(LEG_NAMES, p.searching, p.elevation, strict=True)
    )
    t.add_row("reflexes", legs + "   (S searching, E elevation)")
    return t


@contextmanager
def live_panel(console: Console, enabled: bool) -> Iterator[Callable[[Progress], None] | None]:
    """A transient live panel on a terminal (the ``on_progress`` callback), or None."""
    if not enabled:
        yield None
        return
    from rich.live import Live

    live = Live(console=console, auto_refresh=False, transient=True)
    live.start()
    try:
        yield lambda p: live.update(progress_panel(p), refresh=True)
    finally:
        live.stop()


def live_announcer(host: str) -> Callable[[str], None]:
    """For ``--live``: the warning, printed before the server starts, when ``host`` is not loopback; and
    the callback that prints the URL once it listens (stderr, so ``--json`` stays one object)."""
    from amosctl.view.live import exposure_warning

    warning = exposure_warning(host)
    if warning is not None:
        typer.echo(f"warning: {warning}", err=True)
    return lambda url: typer.echo(f"live view: {url} (in Foxglove: Open connection, WebSocket)", err=True)


def register(app: typer.Typer) -> None:
    """Add ``run`` to ``app``."""

    @app.command("run")
    def run_cmd(
        profile: str | None = typer.Option(
            None,
            "--profile",
            "-p",
            help="Profile: a shipped name or a path (default: the mission's, else flat).",
        ),
        body: str | None = body_option(),
        driver: str | None = typer.Option(
            None, "--driver", help="sim | mboard | dynamixel | feetech | replay (default: the profile's)."
        ),
        world: str | None = typer.Option(None, "--world", help="Simulator world: name or path."),
        mission: str | None = typer.Option(None, "--mission", help="Mission file to run (missions/*.toml)."),
        duration: float | None = typer.Option(None, "--duration", help="Run length in body seconds."),
        mi: float | None = typer.Option(None, "--mi", help=f"Fixed MI for the whole run ({MI_RANGE_TEXT})."),
        gait: str | None = typer.Option(None, "--gait", help="A gait name from the profile, or 'auto'."),
        calibration: str | None = typer.Option(None, "--calibration", help="Calibration file or name."),
        log: str | None = typer.Option(None, "--log", help="Log path (default: logs/run-<UTC time>.mcap)."),
        realtime: bool = typer.Option(False, "--realtime", help="Pace the simulator in wall time."),
        damage: list[str] = typer.Option([], "--damage", help="JOINT=limp|locked\\[@S], repeatable."),
        summary_json: str | None = typer.Option(None, "--summary-json", help="Also write the summary here."),
        port: str | None = typer.Option(None, "--port", help="Serial port of the MBoard."),
        allow_port_url: bool = allow_port_url_option(),
        seed: int | None = typer.Option(None, "--seed", help="Seed (default: the profile's)."),
        replay_log: str | None = typer.Option(None, "--replay-log", help="The log a replay driver reads."),
        camera: bool = typer.Option(False, "--camera", help="Log camera frames (sim: render the camera)."),
        json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON instead of a table."),
        force: bool = typer.Option(
            False, "--force", help="Replace --log/--summary-json even if they are not amosctl files."
        ),
        live: bool = typer.Option(False, "--live", help="Also serve the log's channels to Foxglove live."),
        live_host: str = typer.Option(
            "127.0.0.1", "--live-host", help="Live view address (a warning if not loopback)."
        ),
        live_port: int = typer.Option(8765, "--live-port", help="Live view port (0: any free port)."),
        video: str | None = typer.Option(
            None, "--video", help="Also write an MP4 of the walk, drawn from the log (simulator only)."
        ),
    ) -> None:
        """Walk the robot with the adaptive neural controller; log every step; print a summary."""
        from amosctl.app.run import RunRequest, run
        from amosctl.commands.render import print_json, stdout_console

        request = RunRequest(
            profile=profile,
            body=body,
            driver=driver,
            world=world,
            mission=mission,
            duration_s=duration,
            mi=mi,
            gait=gait,
            calibration=calibration,
            log=log,
            realtime=realtime,
            damage=list(damage),
            port=port,
            allow_port_url=allow_port_url,
            seed=seed,
            replay_log=replay_log,
            camera=camera,
            summary_json=summary_json,
            force=force,
            live=live,
            live_host=live_host,
            live_port=live_port,
            video=video,
        )
        console = stdout_console()
        on_live = live_announcer(live_host) if live else None
        with live_panel(console, sys.stdout.isatty() and not json_out) as on_progress:
            result = run(request, on_progress=on_progress, on_live=on_live)
        if result.error is not None and result.summary.steps == 0:
            raise result.error  # nothing ran: the error says it all
        for note in result.notes:
            typer.echo(f"note: {note}", err=True)
        if result.video_error is not None:
            typer.echo(f"warning: {result.video_error.message}", err=True)
        elif result.video is not None:
            typer.echo(f"video: {result.video}", err=True)
        data = result.summary.as_dict()
        if json_out:
            print_json(data)
        else:
            console.print(summary_table(data))
        failure = result.failure()
        if failure is not None:
            raise failure
