"""``amosctl video LOG -o run.mp4``: an MP4 of a simulator run, drawn from the link poses in its log.

Examples::

    amosctl video logs/run.mcap -o run.mp4
    amosctl video logs/run.mcap -o wide.mp4 --size 1280x720 --fps 25 --distance 2.5

A log without body geometry (an MBoard run, a log of format 1) is refused with the reason (exit 2).
"""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("video")(video_command)


def _size(text: str) -> tuple[int, int]:
    from amosctl.errors import ConfigError

    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    return w, h


def video_command(
    log: Path = typer.Argument(..., metavar="LOG.mcap", help="A simulator run's log."),
    output: Path = typer.Option(..., "-o", "--output", help="The MP4 to write."),
    size: str = typer.Option("640x480", "--size", help="Frame size WIDTHxHEIGHT (even numbers)."),
    fps: float | None = typer.Option(
        None, "--fps", help="Frames per second (default: one per logged link pose, 13.4 at 37.2 ms steps)."
    ),
    distance: float = typer.Option(1.4, "--distance", help="Camera distance from the trunk (m)."),
    no_overlay: bool = typer.Option(False, "--no-overlay", help="No time, MI/gait and reflex text."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as one JSON object."),
    force: bool = typer.Option(False, "--force", help="Replace an output that is not an amosctl video."),
) -> None:
    """Render an MP4 of a logged simulator walk, from a camera that follows the robot."""
    import json

    from amosctl.app.video import VideoRequest, video
    from amosctl.commands.render import key_value_table, stdout_console

    width, height = _size(size)
    request = VideoRequest(str(log), str(output), width, height, fps, distance, not no_overlay, force)
    result = video(request)
    data = result.as_dict()
    if as_json:
        typer.echo(json.dumps(data))
        return
    stdout_console().print(key_value_table(f"video {log} -> {output}", list(data.items())))
