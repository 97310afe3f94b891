"""``amosctl replay LOG.mcap``: feed a log's recorded sensors back through the controller.

The controller is rebuilt from the log itself (the profile and calibration stored in its metadata) and
receives the same inputs (MI, direction, switches) at the same steps, so for the same amosctl version
its commands must equal the recorded ones. ``--check`` runs as fast as possible and reports the largest
|recorded - recomputed| motor value and the first step where they differ (exit 1 if they do).

Timing follows ``ros2 bag play``: ``--rate 1.0`` is recorded speed, ``--rate 2`` twice as fast, ``--fast``
as fast as possible; ``--start-offset S`` skips the first S seconds; ``--loop`` starts again at the end
(Ctrl-C stops). Examples::

    amosctl replay logs/run-20261213-081500.mcap --check
    amosctl replay logs/run-20261213-081500.mcap --rate 0.5 --start-offset 5
"""

from __future__ import annotations

import json
import tomllib
from typing import TYPE_CHECKING, Any

import typer

from amosctl import __version__
from amosctl.errors import AmosError, ConfigError

if TYPE_CHECKING:
    from amosctl.profile import Profile
    from amosctl.runtime.calibration import Calibration


def controller_from_log(run: dict[str, str], source: str) -> tuple[Profile, Calibration | None]:
    """The profile and calibration a log was recorded with (from its ``amosctl.run`` metadata)."""
    from amosctl.profile import profile_from_dump
    from amosctl.runtime.calibration import Calibration
    from amosctl.tomlconfig import validate

    text = run.get("profile_json")
    if not text:
        raise ConfigError("the log has no profile_json metadata (not written by amosctl run?)", file=source)
    try:
        dump = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"profile_json metadata is not JSON: {exc}", file=source) from None
    try:
        profile = profile_from_dump(dump, f"{source} (profile_json)")
    except ConfigError as exc:
        raise ConfigError(
            f"{exc.message}; the log's profile does not fit this amosctl ({__version__}; the log was "
            f"recorded by {run.get('version', '?')})"
        ) from None
    calibration = None
    cal_text = run.get("calibration_toml", "")
    if cal_text:
        try:
            data = tomllib.loads(cal_text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"calibration_toml metadata is not TOML: {exc}", file=source) from None
        calibration = validate(Calibration, data, file=f"{source} (calibration_toml)")
    return profile, calibration


def replay(
    log: str,
    *,
    fast: bool = True,
    rate: float = 1.0,
    start_offset_s: float = 0.0,
    loop: bool = False,
    tolerance: float = 0.0,
) -> dict[str, Any]:
    """Replay ``log`` through the controller; returns the report (see the module docstring)."""
    from amosctl.commands.compose import make_controller
    from amosctl.drivers.replay import ReplayDriver
    from amosctl.runtime.behaviour import RecordedBehaviour
    from amosctl.runtime.loop import ControlLoop, LoopOptions

    driver = ReplayDriver(log, start_offset_s=start_offset_s, loop=loop, tolerance=tolerance)
    driver.open()
    profile, calibration = controller_from_log(driver.run_metadata, log)
    controller = make_controller(profile, calibration)
    behaviour = RecordedBehaviour(driver.drive_events, lambda: driver.current_step)
    result = ControlLoop(
        profile=profile,
        driver=driver,
        controller=controller,
        behaviour=behaviour,
        log=None,
        options=LoopOptions(realtime=not fast, rate=rate, park=False),
    ).run()
    if result.error is not None:
        raise result.error
    cmp = driver.comparison
    return {
        "log": log,
        "profile": driver.run_metadata.get("profile"),
        "recorded_version": driver.run_metadata.get("version"),
        "steps": cmp.steps,
        "max_abs_diff": cmp.max_abs_diff,
        "first_divergent_step": cmp.first_divergent_step,
        "max_diff_step": cmp.max_diff_step,
        "max_diff_motor": cmp.max_diff_motor,
        "tolerance": tolerance,
        "wall_s": round(result.wall_s, 4),
        "steps_per_s": round(cmp.steps / result.wall_s, 1) if result.wall_s > 0 else None,
        "ended": result.ended,
        "loop": result.cadence,
    }


def register(app: typer.Typer) -> None:
    """Add ``replay`` to ``app``."""

    @app.command("replay")
    def replay_cmd(
        log: str = typer.Argument(..., help="The log to replay (.mcap)."),
        check: bool = typer.Option(False, "--check", help="Compare recomputed with recorded commands."),
        json_out: bool = typer.Option(False, "--json", help="Print the report as one JSON object."),
        rate: float = typer.Option(1.0, "--rate", "-r", help="Speed factor (1.0 = recorded speed)."),
        fast: bool = typer.Option(False, "--fast", help="As fast as possible."),
        start_offset: float = typer.Option(
            0.0, "--start-offset", help="Skip the first S seconds of the log."
        ),
        loop: bool = typer.Option(False, "--loop", "-l", help="Start again at the end (Ctrl-C stops)."),
        tolerance: float = typer.Option(0.0, "--tolerance", help="|diff| above this counts as divergent."),
    ) -> None:
        """Feed a log's sensors back through the controller (see `--check`)."""
        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table

        if not rate > 0:
            raise ConfigError(f"--rate must be > 0, got {rate}", field="--rate", allowed="> 0")
        if check and (loop or start_offset > 0):
            raise ConfigError(
                "--check replays the whole log from its first step; drop --loop / --start-offset",
                field="--check",
            )
        report = replay(
            log,
            fast=fast or check,
            rate=rate,
            start_offset_s=start_offset,
            loop=loop,
            tolerance=tolerance,
        )
        if json_out:
            typer.echo(json.dumps(report, indent=2))
        else:
            table = Table(
                title="replay" + (" --check" if check else ""), show_header=False, title_justify="left"
            )
            table.add_column("key", style="bold")
            table.add_column("value")
            for key, value in report.items():
                if key == "loop":
                    value = ", ".join(f"{k} {v}" for k, v in value.items() if v is not None)
                table.add_row(key, "-" if value is None else escape(str(value)))  # text, not markup
            Console().print(table)
        if check and report["first_divergent_step"] is not None:
            raise AmosError(
                f"replay diverged from the recording at step {report['first_divergent_step']} "
                f"(max |diff| {report['max_abs_diff']:.3g})",
                exit_code=1,
            )
