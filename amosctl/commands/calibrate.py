"""``amosctl calibrate-forward-models``: learn the six forward models on a body and write a calibration.

The robot walks forward in the normal condition (flat ground, the chosen gait, searching and elevation
off so nothing but the gait shapes the foot signals) while every leg's forward model learns online from
the start. Each leg stops learning at the stop criterion of ``[controller.forward_model]`` (|low-pass
error| below ``stop_threshold`` for ``stop_steps`` steps); when all six have stopped, or after
``--max-steps``, the robot parks and the calibration is written. Exit 1 if a leg did not converge (the
file is still written, with ``converged = false`` for that leg, so it can be inspected). Ctrl-C parks the
robot and writes nothing unless every leg had already converged.

Example (this made the shipped ``calibrations/amos2-sim.toml``)::

    amosctl calibrate-forward-models --driver sim --out calibrations/amos2-sim.toml
"""

from __future__ import annotations

import json
import sys
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import typer

from amosctl.errors import AmosError

if TYPE_CHECKING:
    from amosctl.drivers.sim import World
    from amosctl.runtime.controller.forward_model import LegModelStatus


def enlarged_world(name: str, field_m: float) -> World:
    """The world ``name`` with each ground patch extended to at least ``field_m`` around the start."""
    from amosctl.drivers.sim import load_world

    world = load_world(name)
    sx, sy, half = world.start.x, world.start.y, field_m / 2
    patches = [
        p.model_copy(
            update={
                "x": (min(p.x[0], sx - half), max(p.x[1], sx + half)),
                "y": (min(p.y[0], sy - half), max(p.y[1], sy + half)),
            }
        )
        for p in world.patches
    ]
    return world.model_copy(update={"patches": patches})


def calibrate(
    *,
    driver_kind: str = "sim",
    profile_name: str = "flat",
    mi: float | None = None,
    out: Path,
    max_steps: int | None = None,
    world: str | None = None,
    port: str | None = None,
    seed: int | None = None,
    log: str | None = None,
    on_step: Any = None,
) -> dict[str, Any]:
    """Run the calibration walk and write the file; returns the report (see the module docstring)."""
    from amosctl.commands.compose import default_log_path, log_snapshot_names, make_driver, run_metadata
    from amosctl.profile import load_profile, profile_from_dump
    from amosctl.robot import LEG_NAMES
    from amosctl.runtime.behaviour import BehaviourSelector
    from amosctl.runtime.calibration import Calibration, LegCalibration, Legs, make_meta, write_calibration
    from amosctl.runtime.controller.controller import Controller
    from amosctl.runtime.log import LogWriter
    from amosctl.runtime.loop import ControlLoop, LoopOptions

    loaded = load_profile(profile_name)
    walk = loaded.profile.calibration
    mi = walk.mi if mi is None else mi
    max_steps = walk.max_steps if max_steps is None else max_steps
    # the calibration walk: learning on from the initial weights, reflexes off, straight ahead
    data = loaded.profile.model_dump(mode="json")
    data["controller"]["forward_model"]["frozen"] = False
    data["controller"]["local_leg"]["searching"] = False
    data["controller"]["local_leg"]["elevation"] = False
    data["controller"]["backbone"]["enabled"] = False
    data["walk"] = {"gait": None, "direction": "forward"}
    data["controller"]["cpg"]["mi"] = mi
    profile = profile_from_dump(data, str(loaded.path))
    seed = profile.run.seed if seed is None else seed
    world_name = (world or walk.world) if driver_kind == "sim" else None
    controller = Controller(profile.controller)
    if driver_kind == "sim":
        from amosctl.drivers.sim import SimDriver

        driver = SimDriver(
            world=enlarged_world(world_name, walk.field_m),
            config=profile.sim,
            step_s=profile.loop.step_s,
            seed=seed,
        )
    else:
        driver = make_driver(driver_kind, profile, port=port, seed=seed)
    behaviour = BehaviourSelector(profile, mi=mi)
    log_path = Path(log) if log else default_log_path("calibrate")
    meta = run_metadata(
        profile_name=loaded.name,
        profile=profile,
        calibration=None,
        calibration_path=None,
        driver=driver,
        world=world_name,
        seed=seed,
        extra={"purpose": "calibrate-forward-models"},
    )
    writer = LogWriter(log_path, meta, log_snapshot_names(controller.snapshot_names()), profile.log)

    window = profile.controller.forward_model.stop_steps
    recent = deque(maxlen=window)  # |low-pass error| of the six legs over the last stop_steps steps

    def done() -> bool:
        status = controller.forward_model_status()
        recent.append([abs(s.lowpass_error) for s in status])
        if on_step is not None:
            on_step(controller.step_count, status)
        return all(s.converged for s in status)

    try:
        result = ControlLoop(
            profile=profile,
            driver=driver,
            controller=controller,
            behaviour=behaviour,
            log=writer,
            options=LoopOptions(duration_s=max_steps * profile.loop.step_s, until=done),
        ).run()
    finally:
        writer.close()
    if result.error is not None:
        raise result.error
    status = controller.forward_model_status()
    params = controller.forward_model_params()
    # final error: mean |low-pass error| over the last stop_steps steps, a figure that a single edge
    # mismatch (one step of |e| = 2) does not dominate
    final = np.mean(np.array(recent), axis=0) if recent else np.full(len(LEG_NAMES), np.nan)
    legs = {}
    for i, name in enumerate(LEG_NAMES):
        s = status[i]
        legs[name] = LegCalibration(
            w_rec=float(params.w_rec[i]),
            w_in=float(params.w_in[i]),
            bias=float(params.bias[i]),
            converged=s.converged,
            steps_to_convergence=s.steps_to_convergence,
            final_error=float(final[i]),
        )
    calibration = Calibration(
        meta=make_meta(
            driver=driver.info.name,
            world=world_name,
            mi=mi,
            profile=loaded.name,
            steps=result.steps,
            seed=seed,
        ),
        legs=Legs(**legs),
    )
    if result.interrupted and not calibration.all_converged:
        # never replace a (possibly good) calibration with a half-learned one
        raise AmosError(f"interrupted before every leg converged; {out} was not written", exit_code=130)
    write_calibration(calibration, out)
    fm = profile.controller.forward_model
    return {
        "out": str(out),
        "driver": driver.info.name,
        "world": world_name,
        "mi": mi,
        "steps": result.steps,
        "max_steps": max_steps,
        "all_converged": calibration.all_converged,
        "ended": result.ended,
        "interrupted": result.interrupted,
        "stop_criterion": {"threshold": fm.stop_threshold, "steps": fm.stop_steps},
        "legs": {
            name: {
                "converged": legs[name].converged,
                "steps_to_convergence": legs[name].steps_to_convergence,
                "final_error": round(legs[name].final_error, 6),
                "w_rec": legs[name].w_rec,
                "w_in": legs[name].w_in,
                "bias": legs[name].bias,
            }
            for name in LEG_NAMES
        },
        "log": str(log_path),
    }


def register(app: typer.Typer) -> None:
    """Add ``calibrate-forward-models`` to ``app``."""

    @app.command("calibrate-forward-models")
    def calibrate_cmd(
        driver: str = typer.Option("sim", "--driver", help="sim | mboard"),
        profile: str = typer.Option("flat", "--profile", "-p", help="Profile: a shipped name or a path."),
        mi: float | None = typer.Option(
            None, "--mi", help="MI to walk while learning (default: \\[calibration] mi, 0.06)."
        ),
        out: str = typer.Option(
            None, "--out", help="Calibration file to write (default calibrations/amos2-<driver>.toml)."
        ),
        max_steps: int | None = typer.Option(
            None, "--max-steps", min=1, help="Give up after N steps (10000)."
        ),
        world: str | None = typer.Option(
            None, "--world", help="Simulator world (default: \\[calibration] world)."
        ),
        port: str | None = typer.Option(None, "--port", help="Serial port of the MBoard."),
        seed: int | None = typer.Option(None, "--seed", help="Seed (default: the profile's)."),
        log: str | None = typer.Option(
            None, "--log", help="Log of the walk (default logs/calibrate-*.mcap)."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Learn the six forward models while walking; write a calibration file."""
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn
        from rich.table import Table

        from amosctl.robot import LEG_NAMES

        if driver not in ("sim", "mboard"):
            raise AmosError(f"--driver must be sim or mboard, got {driver!r}", exit_code=2)
        if mi is not None and not 0.0 <= mi <= 0.5:
            raise AmosError(f"--mi must be within 0..0.5, got {mi}", exit_code=2)
        from amosctl.profile import load_profile

        out_path = Path(out) if out else Path("calibrations") / f"amos2-{driver}.toml"
        total = max_steps or load_profile(profile).profile.calibration.max_steps
        console = Console()
        progress = None
        on_step = None
        if sys.stdout.isatty() and not json_out:
            progress = Progress(
                TextColumn("{task.fields[leg]}"),
                BarColumn(),
                TextColumn("{task.fields[state]}"),
                console=console,
                transient=False,
            )
            tasks = [progress.add_task("", total=total, leg=leg, state="") for leg in LEG_NAMES]

            def on_step(step: int, status: tuple[LegModelStatus, ...]) -> None:
                if step % 10:
                    return
                for task, s in zip(tasks, status, strict=True):
                    if s.converged:
                        progress.update(task, completed=total, state=f"converged at {s.steps_to_convergence}")
                    else:
                        progress.update(task, completed=step, state=f"|lp error| {abs(s.lowpass_error):.3f}")
                progress.refresh()

            progress.start()
        try:
            report = calibrate(
                driver_kind=driver,
                profile_name=profile,
                mi=mi,
                out=out_path,
                max_steps=max_steps,
                world=world,
                port=port,
                seed=seed,
                log=log,
                on_step=on_step,
            )
        finally:
            if progress is not None:
                progress.stop()
        if json_out:
            typer.echo(json.dumps(report, indent=2))
        else:
            table = Table(
                title=f"forward models -> {report['out']} ({report['steps']} steps)", title_justify="left"
            )
            for col in ("leg", "converged", "steps to convergence", "final |error|", "W_R", "W_I", "B"):
                table.add_column(col)
            for leg, r in report["legs"].items():
                table.add_row(
                    leg,
                    "yes" if r["converged"] else "[red]no[/red]",
                    str(r["steps_to_convergence"] if r["steps_to_convergence"] is not None else "-"),
                    f"{r['final_error']:.4f}",
                    f"{r['w_rec']:.4f}",
                    f"{r['w_in']:.4f}",
                    f"{r['bias']:.4f}",
                )
            console.print(table)
        if not report["all_converged"]:
            missing = ", ".join(leg for leg, r in report["legs"].items() if not r["converged"])
            why = (
                "" if report["ended"] in ("duration", "condition") else f"; the walk ended: {report['ended']}"
            )
            raise AmosError(
                f"forward models of {missing} did not converge within {report['max_steps']} steps{why} "
                f"(written anyway to {report['out']})",
                exit_code=1,
            )
