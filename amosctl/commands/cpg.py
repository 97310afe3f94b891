"""``amosctl cpg``: run the controller open loop and show the gait it generates.

No body is involved: foot contacts are missing (taken as expected), so the pattern is the pure CPG-based
one. Prints the CPG period (steps and Hz), swing and stance durations, and each leg's swing-onset phase
relative to R3 (hind right) with a text gait diagram; ``--json`` prints the same as one JSON object.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from amosctl.app.cpg import OpenLoopCpg


def register(app: typer.Typer) -> None:
    """Add the ``cpg`` command to ``app``."""

    @app.command("cpg")
    def cpg(
        mi: float = typer.Option(
            0.19, "--mi", help="Modulatory input MI (0.02 slow wave .. 0.19 fast tripod)."
        ),
        steps: int = typer.Option(400, "--steps", min=1, max=1_000_000, help="Controller steps to run."),
        chaotic: bool = typer.Option(False, "--chaotic", help="Use the chaotic CPG variant (MI ignored)."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
    ) -> None:
        """Run the CPG-based control open loop and print period, swing/stance and leg phases."""
        from amosctl.app.cpg import open_loop_cpg

        result = open_loop_cpg(mi, steps, chaotic=chaotic)
        if as_json:
            typer.echo(json.dumps(result.as_dict()))
            return
        _print_report(result)


def _print_report(cpg: OpenLoopCpg) -> None:
    from rich.console import Console
    from rich.table import Table

    from amosctl.commands.render import gait_diagram
    from amosctl.robot import LEG_NAMES
    from amosctl.runtime.controller.gait import REFERENCE_LEG

    result, swing, step_s = cpg.as_dict(), cpg.report.swing, cpg.step_s
    console = Console()
    period = result["period_steps"]
    what = "chaotic CPG" if result["mode"] == "chaotic" else f"MI {result['mi']:g}"
    summary = Table(title=f"CPG open loop, {what}, {result['steps']} steps", show_header=False)
    summary.add_column("name", style="bold")
    summary.add_column("value", justify="right")
    summary.add_column("unit")
    summary.add_row("period_steps", f"{period:.2f}", f"steps ({period * step_s:.3f} s)")
    summary.add_row("frequency_hz", f"{result['frequency_hz']:.3f}", "Hz")
    summary.add_row("swing_steps", f"{result['swing_steps']:.2f}", "steps")
    summary.add_row("stance_steps", f"{result['stance_steps']:.2f}", "steps")
    duty = result["stance_steps"] / (result["swing_steps"] + result["stance_steps"])
    summary.add_row("duty factor", f"{duty:.2f}", "stance / cycle")
    console.print(summary)

    diagram = gait_diagram(
        swing, LEG_NAMES, result["phase"], period=period, reference=REFERENCE_LEG, width=console.width
    )
    console.print(diagram)
