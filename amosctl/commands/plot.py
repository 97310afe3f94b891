"""``amosctl plot LOG``: the figures of a logged run, as PNG or SVG files.

Gait diagram, MI and terrain class, S and E per leg with thresholds and onsets, one leg's joint angles,
electrical power and energy, and the body's path: whichever the log holds data for (a panel it cannot feed
is left out and the output says why). ``--json`` prints what was written as one JSON object.
"""

from __future__ import annotations

import re
from pathlib import Path

import typer

from amosctl.errors import ConfigError


def register(app: typer.Typer) -> None:
    """Add the ``plot`` command to ``app``."""
    app.command("plot")(plot_command)


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*", text)
    if match is None:
        raise ConfigError(f"{text!r} is not WIDTHxHEIGHT in pixels", field="--size", allowed="e.g. 1600x900")
    return int(match.group(1)), int(match.group(2))


def plot_command(
    log: Path = typer.Argument(..., metavar="LOG.mcap", help="A finished run's log (sim, MBoard or replay)."),
    out: Path | None = typer.Option(
        None, "--out", help="Folder for the figures (default: LOG-plots next to the log)."
    ),
    leg: str = typer.Option("R1", "--leg", help="The leg whose joint angles are drawn (R1..L3)."),
    fmt: str = typer.Option("png", "--format", help="Image format: png or svg."),
    size: str = typer.Option("1600x900", "--size", help="Figure size, WIDTHxHEIGHT in pixels."),
    skip: float | None = typer.Option(None, "--skip", help="Seconds to leave out after the first step."),
    until: float | None = typer.Option(None, "--until", help="Stop at this log time, s."),
    force: bool = typer.Option(
        False, "--force", help="Replace existing files even when they are not amosctl plot images."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as one JSON object."),
) -> None:
    """Draw a log's gait diagram, MI/terrain, S and E, joint angles, power and path as image files."""
    from amosctl.app.plot import PlotRequest, plot
    from amosctl.commands.render import key_value_table, print_json, stdout_console

    request = PlotRequest(
        log=str(log),
        out=None if out is None else str(out),
        leg=leg.strip().upper(),
        format=fmt.strip().lower(),
        size_px=_size(size),
        skip_s=skip,
        until_s=until,
        force=force,
    )
    result = plot(request)
    if as_json:
        print_json(result.as_dict())
        return
    rows = [(f"drew {name}", path) for name, path in result.files.items()]
    rows += [(f"skipped {name}", why) for name, why in result.skipped.items()]
    rows += [("note", note) for note in result.notes]
    start, end = result.window_s
    window = f"{start:.2f} .. {end:.2f} s, {result.steps} steps, drawn in {result.render_s:.1f} s"
    rows.append(("window", window))
    stdout_console().print(key_value_table(f"figures of {log} -> {result.out}", rows))
