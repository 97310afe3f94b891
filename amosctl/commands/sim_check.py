"""`amosctl sim-check`: stand the simulated robot, walk it open loop with a fixed tripod, report.

A quick health check of the simulator (not of the neural controller): distance, speed, energy, final
attitude, whether it fell, and how much faster than real time the physics ran.
"""

from __future__ import annotations

import json
import math
import time

import typer


def _check(world: str, seconds: float, show_progress: bool) -> dict[str, object]:
    from rich.progress import Progress

    from amosctl.drivers.sim import SimDriver, TripodPattern
    from amosctl.robot import MotorCommand

    pattern = TripodPattern()
    with SimDriver(world=world) as sim:
        sim.open()
        sim.start()
        stand = sim.config.stand
        for _ in range(int(round(pattern.stand_s / sim.step_s))):
            sim.read()
            sim.write(MotorCommand(stand.motor_values()))
        start = sim.ground_truth().position_m.copy()
        energy0 = sim.energy_j
        steps = int(round(seconds / sim.step_s))
        wall0 = time.perf_counter()
        with Progress(transient=True, disable=not show_progress) as progress:
            task = progress.add_task(f"walking on {sim.world.name}", total=steps)
            done = 0
            for k in range(steps):
                sim.read()
                sim.write(MotorCommand(pattern.command(k * sim.step_s, stand)))
                done = k + 1
                if k % 27 == 0:
                    progress.update(task, completed=done)
                if sim.ground_truth().fell:
                    break
        wall = time.perf_counter() - wall0
        truth = sim.ground_truth()
        walked = done * sim.step_s
        distance = float(math.hypot(*(truth.position_m[:2] - start[:2])))
        energy = sim.energy_j - energy0
        return {
            "world": sim.world.name,
            "seconds": walked,
            "distance_m": distance,
            "mean_speed_m_s": distance / walked if walked > 0 else 0.0,
            "energy_j": energy,
            "energy_per_m_j": energy / distance if distance > 1e-3 else None,
            "roll_deg": truth.roll_deg,
            "pitch_deg": truth.pitch_deg,
            "fell": truth.fell,
            "real_time_factor": walked / wall if wall > 0 else None,
        }


def register(app: typer.Typer) -> None:
    """Add ``sim-check`` to ``app``."""

    @app.command("sim-check")
    def sim_check(
        world: str = typer.Option(
            "flat", "--world", help="World name (see worlds/) or path to a world TOML."
        ),
        seconds: float = typer.Option(
            10.0, "--seconds", min=0.1, max=3600, help="Walking time (simulated s)."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    ) -> None:
        """Stand the simulated robot, walk it open loop with a fixed tripod, and report the result."""
        from rich.console import Console
        from rich.table import Table

        result = _check(world, seconds, show_progress=not as_json and seconds >= 5)
        if as_json:
            typer.echo(json.dumps(result))
            return
        table = Table(title=f"sim-check: {result['world']}", show_header=True)
        table.add_column("metric")
        table.add_column("value", justify="right")

        def fmt(value: object, spec: str) -> str:
            return "-" if value is None else format(value, spec)

        rows = [
            ("world", str(result["world"])),
            ("seconds", fmt(result["seconds"], ".2f")),
            ("distance_m", fmt(result["distance_m"], ".3f")),
            ("mean_speed_m_s", fmt(result["mean_speed_m_s"], ".3f")),
            ("energy_j", fmt(result["energy_j"], ".1f")),
            ("energy_per_m_j", fmt(result["energy_per_m_j"], ".1f")),
            ("roll_deg", fmt(result["roll_deg"], ".2f")),
            ("pitch_deg", fmt(result["pitch_deg"], ".2f")),
            ("fell", "yes" if result["fell"] else "no"),
            ("real_time_factor", fmt(result["real_time_factor"], ".1f")),
        ]
        for name, value in rows:
            table.add_row(name, value)
        Console().print(table)
