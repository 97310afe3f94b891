"""``amosctl run``: walk a body with the controller, log every step, print a summary.

Examples::

    amosctl run --profile rough --duration 20              # the simulator, rough world, 20 s
    amosctl run --mission missions/gait-switching.toml     # segments + success criteria
    amosctl run --gait slow_wave --damage R1.FTi=limp@5    # damage a joint 5 s in
    amosctl run --driver mboard --port /dev/ttyUSB0        # the real robot (paced in real time)

Ctrl-C (or SIGTERM) parks the legs, stops the body and finishes the log; a second Ctrl-C aborts the park.
Exit codes: 0 done (also after a clean Ctrl-C), 1 driver fault / watchdog, 2 bad configuration,
3 a mission criterion failed, 130 the park was aborted.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from amosctl.errors import AmosError

if TYPE_CHECKING:
    from rich.console import RenderableType

    from amosctl.profile import Profile
    from amosctl.runtime.loop import Progress, RunResult
    from amosctl.runtime.mission import Mission, MissionProgress
    from amosctl.runtime.summary import CriterionResult, RunSummary

EXIT_MISSION_FAILED = 3
EXIT_PARK_ABORTED = 130


@dataclass(slots=True)
class RunRequest:
    """The command line of ``amosctl run``, as data (tests and other commands build one directly)."""

    profile: str | None = None
    """Profile name or path; None: the mission's profile, else ``flat``."""
    driver: str | None = None
    world: str | None = None
    mission: str | None = None
    duration_s: float | None = None
    mi: float | None = None
    gait: str | None = None
    calibration: str | None = None
    log: str | None = None
    realtime: bool = False
    damage: list[str] = field(default_factory=list)
    port: str | None = None
    seed: int | None = None
    replay_log: str | None = None
    camera: bool = False
    """Render (sim) or replay the camera and log its frames even without gait auto."""


def _criteria(mission: Mission, progress: MissionProgress, result: RunResult) -> list[CriterionResult]:
    from amosctl.runtime.summary import CriterionResult

    crit = mission.success
    out = []
    d, fwd = result.distance_m, result.forward_m
    if crit.min_distance_m is not None:
        out.append(
            CriterionResult(
                "min_distance_m", crit.min_distance_m, d, d is not None and d >= crit.min_distance_m
            )
        )
    if crit.min_path_m is not None:
        path = result.path_m
        out.append(
            CriterionResult("min_path_m", crit.min_path_m, path, path is not None and path >= crit.min_path_m)
        )
    if crit.min_forward_m is not None:
        target = crit.min_forward_m
        ok = fwd is not None and (fwd >= target if target >= 0 else fwd <= target)
        out.append(CriterionResult("min_forward_m", target, fwd, ok))
    if crit.not_fallen:
        out.append(
            CriterionResult(
                "not_fallen", True, None if result.fell is None else not result.fell, result.fell is False
            )
        )
    if crit.completed:
        done = progress.completed and not result.interrupted and result.error is None
        out.append(CriterionResult("completed", True, done, done))
    if crit.max_energy_per_m_j is not None:
        epm = None
        if result.energy_j is not None and d is not None and d > 1e-6:
            epm = result.energy_j / d
        out.append(
            CriterionResult(
                "max_energy_per_m_j",
                crit.max_energy_per_m_j,
                epm,
                epm is not None and epm <= crit.max_energy_per_m_j,
            )
        )
    return out


def needs_terrain(request: RunRequest, profile: Profile, mission: Mission | None) -> bool:
    """True when some gait of this run is ``auto`` (chosen from the terrain class)."""
    if request.mi is not None:
        return False
    if request.gait is not None:
        return request.gait == "auto"
    if mission is not None and any(seg.gait == "auto" for seg in mission.segment):
        return True
    return profile.walk.gait == "auto"


def execute(
    request: RunRequest, *, on_progress: Callable[[Progress], None] | None = None
) -> tuple[RunSummary, RunResult]:
    """Compose and run; returns (summary, result). Raises AmosError for bad configuration only."""
    from amosctl.commands.compose import (
        default_log_path,
        log_snapshot_names,
        make_controller,
        make_driver,
        resolve_calibration,
        run_metadata,
    )
    from amosctl.profile import load_profile
    from amosctl.runtime.behaviour import BehaviourSelector
    from amosctl.runtime.log import LogWriter
    from amosctl.runtime.loop import ControlLoop, LoopOptions
    from amosctl.runtime.mission import MissionProgress, load_mission, parse_damage
    from amosctl.runtime.summary import RunSummary

    mission = progress = None
    if request.mission is not None:
        mission, mission_path = load_mission(request.mission)
        progress = MissionProgress(mission, str(mission_path))
    loaded = load_profile(request.profile or (mission.profile if mission is not None else None) or "flat")
    profile = loaded.profile
    driver_kind = request.driver or profile.run.driver
    world = (
        request.world
        or (mission.world if mission is not None and mission.world else None)
        or profile.run.world
    )
    damage = [parse_damage(s) for s in (mission.damage if mission is not None else [])]
    damage += [parse_damage(s) for s in request.damage]
    seed = profile.run.seed if request.seed is None else request.seed
    duration = request.duration_s if request.duration_s is not None else profile.run.duration_s
    if duration is not None and not duration > 0:
        raise AmosError(f"--duration must be > 0 s, got {duration}", exit_code=2)
    calibration, calibration_path = resolve_calibration(profile, request.calibration)
    behaviour = BehaviourSelector(profile, gait=request.gait, mi=request.mi, mission=progress)
    if progress is not None and progress.needs_position and driver_kind != "sim":
        raise AmosError(
            "this mission has distance segments, which need the simulator (--driver sim)", exit_code=2
        )
    auto = needs_terrain(request, profile, mission)
    if auto and driver_kind not in ("sim", "replay"):
        raise AmosError(
            f"gait 'auto' needs camera frames for the terrain classifier; the {driver_kind} driver has none "
            "(use --driver sim or replay, or a fixed --gait)",
            exit_code=2,
        )
    controller = make_controller(profile, calibration)
    driver = make_driver(
        driver_kind,
        profile,
        world=world,
        seed=seed,
        port=request.port,
        replay_log=request.replay_log,
        camera=auto or request.camera,
    )
    if driver_kind != "sim":
        world = None
    log_path = Path(request.log) if request.log else default_log_path("run")
    metadata = run_metadata(
        profile_name=loaded.name,
        profile=profile,
        calibration=calibration,
        calibration_path=calibration_path,
        driver=driver,
        world=world,
        seed=seed,
        extra={"mission": request.mission or "", "damage": ",".join(d.text for d in damage)},
    )
    terrain = None
    if auto:
        from amosctl.terrain.online import TerrainMonitor

        # a body in its own time (sim as fast as possible, replay) classifies inline, in body time:
        # deterministic and faster than real time; a paced run keeps the classifier in its thread.
        terrain = TerrainMonitor.from_config(
            profile.terrain, inline=not (request.realtime or driver.info.realtime)
        )
    try:
        log = LogWriter(log_path, metadata, log_snapshot_names(controller.snapshot_names()), profile.log)
    except BaseException:
        if terrain is not None:
            terrain.close()
        raise
    try:
        loop = ControlLoop(
            profile=profile,
            driver=driver,
            controller=controller,
            behaviour=behaviour,
            log=log,
            terrain=terrain,
            options=LoopOptions(
                duration_s=duration,
                realtime=request.realtime,
                damage=damage,
                park=driver_kind != "replay",
            ),
            on_progress=on_progress,
        )
        result = loop.run()
    finally:
        close_error: AmosError | None = None
        try:
            log.close()
        except AmosError as exc:  # e.g. the disk filled up while finishing the file
            close_error = exc
        if terrain is not None:
            terrain.close()
    if close_error is not None and result.error is None:
        result.error = close_error
    kept_log: Path | None = log_path if log_path.exists() else log.active  # unfinished: still .active
    if result.error is not None and log.steps_written == 0:
        log_path.unlink(missing_ok=True)  # the body never stepped: nothing worth keeping
        kept_log = None
    drive = result.drive or behaviour.current
    summary = RunSummary(
        driver=driver.info.name,
        profile=loaded.name,
        world=world,
        steps=result.steps,
        duration_s=result.duration_s,
        wall_s=result.wall_s,
        distance_m=result.distance_m,
        forward_m=result.forward_m,
        path_m=result.path_m,
        energy_j=result.energy_j,
        fell=result.fell,
        gait=drive.gait if drive else "",
        mi=drive.mi if drive else float("nan"),
        searching_events=result.searching_events,
        elevation_events=result.elevation_events,
        loop=result.cadence,
        log=None if kept_log is None else str(kept_log),
        ended=result.ended,
        parked=result.parked,
        calibration=None if calibration_path is None else str(calibration_path),
        mission=request.mission,
        criteria=_criteria(mission, progress, result) if mission is not None else [],
        faults=result.faults,
        damage=[d.text for d in damage],
    )
    return summary, result


def _fmt(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in value.items())
    return str(value)


def summary_table(data: dict[str, Any]) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="run summary", show_header=False, title_justify="left")
    table.add_column("key", style="bold")
    table.add_column("value")
    for key, value in data.items():
        if key == "criteria":
            for c in value:
                mark = "[green]pass[/green]" if c["passed"] else "[red]FAIL[/red]"
                table.add_row(
                    escape(f"criterion {c['name']}"),
                    f"{mark}  " + escape(f"value {_fmt(c['value'])}, target {_fmt(c['target'])}"),
                )
            continue
        table.add_row(key, escape(_fmt(value)))  # paths and names are text, not rich markup
    return table


def progress_panel(p: Progress) -> RenderableType:
    from rich.table import Table

    from amosctl.robot import LEG_NAMES

    t = Table.grid(padding=(0, 2))
    t.add_column(style="bold")
    t.add_column()
    d = p.drive
    t.add_row("phase", p.phase + (f"  ({p.segment})" if p.segment else ""))
    t.add_row("step", f"{p.step}   body {p.t:7.2f} s   wall {p.wall_s:6.1f} s")
    if d is not None:
        t.add_row(
            "gait",
            f"{d.gait}  MI {d.mi:.3f}  {d.direction}" + ("  auto: " + str(d.terrain) if d.auto else ""),
        )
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
        driver: str | None = typer.Option(
            None, "--driver", help="sim | mboard | replay (default: the profile's)."
        ),
        world: str | None = typer.Option(None, "--world", help="Simulator world: name or path."),
        mission: str | None = typer.Option(None, "--mission", help="Mission file to run (missions/*.toml)."),
        duration: float | None = typer.Option(None, "--duration", help="Run length in body seconds."),
        mi: float | None = typer.Option(None, "--mi", help="Fixed MI for the whole run (0..0.5)."),
        gait: str | None = typer.Option(None, "--gait", help="A gait name from the profile, or 'auto'."),
        calibration: str | None = typer.Option(None, "--calibration", help="Calibration file or name."),
        log: str | None = typer.Option(None, "--log", help="Log path (default: logs/run-<UTC time>.mcap)."),
        realtime: bool = typer.Option(False, "--realtime", help="Pace the simulator in wall time."),
        damage: list[str] = typer.Option([], "--damage", help="JOINT=limp|locked\\[@S], repeatable."),
        summary_json: str | None = typer.Option(None, "--summary-json", help="Also write the summary here."),
        port: str | None = typer.Option(None, "--port", help="Serial port of the MBoard."),
        seed: int | None = typer.Option(None, "--seed", help="Seed (default: the profile's)."),
        replay_log: str | None = typer.Option(None, "--replay-log", help="The log a replay driver reads."),
        camera: bool = typer.Option(False, "--camera", help="Log camera frames (sim: render the camera)."),
        json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON instead of a table."),
    ) -> None:
        """Walk the robot with the adaptive neural controller; log every step; print a summary."""
        from rich.console import Console

        if mi is not None and gait is not None:
            raise AmosError("give either --mi or --gait, not both", exit_code=2)
        request = RunRequest(
            profile=profile,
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
            seed=seed,
            replay_log=replay_log,
            camera=camera,
        )
        console = Console()
        live = None
        on_progress = None
        if sys.stdout.isatty() and not json_out:
            from rich.live import Live

            live = Live(console=console, auto_refresh=False, transient=True)

            def on_progress(p: Progress) -> None:
                live.update(progress_panel(p), refresh=True)

            live.start()
        try:
            summary, result = execute(request, on_progress=on_progress)
        finally:
            if live is not None:
                live.stop()
        if result.error is not None and summary.steps == 0:
            raise result.error  # nothing ran: the error says it all
        data = summary.as_dict()
        write_error: AmosError | None = None
        if summary_json:
            try:
                Path(summary_json).parent.mkdir(parents=True, exist_ok=True)
                Path(summary_json).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
            except OSError as exc:  # the run and its log are done: report, after printing the summary
                write_error = AmosError(f"--summary-json: cannot write {summary_json}: {exc.strerror or exc}")
        if json_out:
            typer.echo(json.dumps(data, indent=2))
        else:
            console.print(summary_table(data))
        if result.error is not None:
            raise result.error
        if write_error is not None:
            raise write_error
        if result.parked == "aborted":
            raise AmosError(
                "park aborted by a second interrupt; the legs were left where they were",
                exit_code=EXIT_PARK_ABORTED,
            )
        if summary.mission_passed is False:
            failed = ", ".join(c.name for c in summary.criteria if not c.passed)
            raise AmosError(f"mission failed: {failed}", exit_code=EXIT_MISSION_FAILED)
