"""``amosctl calibrate-forward-models``: learn the six forward models on a body and write a calibration.

The walk and its stop criterion are described in :mod:`amosctl.app.calibrate`. Exit 1 if a leg did not
converge (the file is still written, with ``converged = false`` for that leg, so it can be inspected).
Ctrl-C parks the robot and writes nothing unless every leg had already converged.

Example (this made the shipped ``calibrations/amos2-sim.toml``)::

    amosctl calibrate-forward-models --driver sim --out calibrations/amos2-sim.toml
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from amosctl.commands.options import allow_port_url_option, body_option
from amosctl.errors import AmosError
from amosctl.runtime.calibration import CalibrationWalkConfig
from amosctl.runtime.outcome import Ended

if TYPE_CHECKING:
    from rich.console import Console

    from amosctl.runtime.controller.forward_model import LegModelStatus

_WALK = CalibrationWalkConfig.model_fields
"""The ``[calibration]`` defaults the help texts quote."""


@contextmanager
def leg_bars(
    console: Console, total: int, enabled: bool
) -> Iterator[Callable[[int, tuple[LegModelStatus, ...]], None] | None]:
    """One progress bar per leg (its |low-pass error|, then the step it converged at), or None."""
    if not enabled:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn

    from amosctl.robot import LEG_NAMES

    columns = (TextColumn("{task.fields[leg]}"), BarColumn(), TextColumn("{task.fields[state]}"))
    bars = Progress(*columns, console=console)
    tasks = [bars.add_task("", total=total, leg=leg, state="") for leg in LEG_NAMES]

    def on_step(step: int, status: tuple[LegModelStatus, ...]) -> None:
        if step % 10:
            return
        for task, s in zip(tasks, status, strict=True):
            if s.converged:
                bars.update(task, completed=total, state=f"converged at {s.steps_to_convergence}")
            else:
                bars.update(task, completed=step, state=f"|lp error| {abs(s.lowpass_error):.3f}")
        bars.refresh()

    bars.start()
    try:
        yield on_step
    finally:
        bars.stop()


def legs_table(report: dict[str, Any]) -> Any:
    from rich.table import Table

    title = f"forward models of {report['body']} -> {report['out']} ({report['steps']} steps)"
    table = Table(title=title, title_justify="left")
    for col in ("leg", "converged", "steps to convergence", "final |error|", "W_R", "W_I", "B"):
        table.add_column(col)
    for leg, r in report["legs"].items():
        steps = r["steps_to_convergence"]
        table.add_row(
            leg,
            "yes" if r["converged"] else "[red]no[/red]",
            str(steps if steps is not None else "-"),
            f"{r['final_error']:.4f}",
            f"{r['w_rec']:.4f}",
            f"{r['w_in']:.4f}",
            f"{r['bias']:.4f}",
        )
    return table


def register(app: typer.Typer) -> None:
    """Add ``calibrate-forward-models`` to ``app``."""

    @app.command("calibrate-forward-models")
    def calibrate_cmd(
        driver: str = typer.Option("sim", "--driver", help="sim | mboard"),
        profile: str = typer.Option("flat", "--profile", "-p", help="Profile: a shipped name or a path."),
        body: str | None = body_option(),
        mi: float | None = typer.Option(
            None,
            "--mi",
            help=f"MI to walk while learning (default: \\[calibration] mi, {_WALK['mi'].default}).",
        ),
        out: str = typer.Option(
            None, "--out", help="Calibration file to write (default calibrations/<body>-<driver>.toml)."
        ),
        max_steps: int | None = typer.Option(
            None, "--max-steps", min=1, help=f"Give up after N steps ({_WALK['max_steps'].default})."
        ),
        world: str | None = typer.Option(
            None, "--world", help="Simulator world (default: \\[calibration] world)."
        ),
        port: str | None = typer.Option(None, "--port", help="Serial port of the MBoard."),
        allow_port_url: bool = allow_port_url_option(),
        seed: int | None = typer.Option(None, "--seed", help="Seed (default: the profile's)."),
        log: str | None = typer.Option(
            None, "--log", help="Log of the walk (default logs/calibrate-*.mcap)."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
        force: bool = typer.Option(
            False, "--force", help="Replace --out/--log even if they are not amosctl files of their kind."
        ),
    ) -> None:
        """Learn the six forward models while walking; write a calibration file."""
        from amosctl.app.calibrate import CalibrateRequest, calibrate
        from amosctl.commands.render import print_json, stdout_console
        from amosctl.profile import load_profile

        request = CalibrateRequest(
            out=Path(out) if out else None,
            driver=driver,
            profile=profile,
            body=body,
            mi=mi,
            max_steps=max_steps,
            world=world,
            port=port,
            allow_port_url=allow_port_url,
            seed=seed,
            log=log,
            force=force,
        )
        total = max_steps or load_profile(profile).profile.calibration.max_steps
        console = stdout_console()
        with leg_bars(console, total, sys.stdout.isatty() and not json_out) as on_step:
            result = calibrate(request, on_step=on_step)
        report = result.as_dict()
        for note in result.notes:
            typer.echo(f"note: {note}", err=True)
        if json_out:
            print_json(report)
        else:
            console.print(legs_table(report))
        if not result.all_converged:
            missing = ", ".join(leg for leg, r in report["legs"].items() if not r["converged"])
            ended = result.ended
            why = "" if ended in (Ended.DURATION, Ended.CONDITION) else f"; the walk ended: {ended}"
            raise AmosError(
                f"forward models of {missing} did not converge within {report['max_steps']} steps{why} "
                f"(written anyway to {report['out']})",
                exit_code=1,
            )
