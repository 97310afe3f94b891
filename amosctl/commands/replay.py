"""``amosctl replay LOG.mcap``: feed a log's recorded sensors back through the controller.

The controller is rebuilt from the log itself (the profile and calibration stored in its metadata) and
receives the same inputs (MI, direction, switches) at the same steps, so for the same amosctl version
its commands must equal the recorded ones. ``--check`` runs as fast as possible and reports the largest
|recorded - recomputed| motor value and the first step where they differ (exit 1 if they do).

Timing follows ``ros2 bag play``: ``--rate 1.0`` is recorded speed, ``--rate 2`` twice as fast, ``--fast``
as fast as possible; ``--start-offset S`` skips the first S seconds; ``--loop`` starts again at the end
(Ctrl-C stops). A replay that starts mid-log cannot be compared with the recording (the controller's
state at that step is not in the log): its table says "not comparable: started mid-log" and its JSON has
``comparable: false`` with the reason. Examples::

    amosctl replay logs/run-20261213-081500.mcap --check
    amosctl replay logs/run-20261213-081500.mcap --rate 0.5 --start-offset 5
"""

from __future__ import annotations

from typing import Any

import typer

from amosctl.errors import AmosError, ConfigError

DIVERGENCE_KEYS = ("max_abs_diff", "first_divergent_step", "max_diff_step", "max_diff_motor")
"""The report's rows that mean nothing when the replay was not comparable."""
NOT_COMPARABLE = "not comparable: started mid-log"


def table_rows(report: dict[str, Any]) -> dict[str, Any]:
    """The report as table rows: the divergence rows of a replay started mid-log say that it is not
    comparable instead of a misleading ``-`` (the reason is in ``comparison_note``)."""
    if report.get("comparable", True):
        return report
    return {k: (NOT_COMPARABLE if k in DIVERGENCE_KEYS else v) for k, v in report.items()}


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
        live: bool = typer.Option(False, "--live", help="Serve the replayed channels to Foxglove live."),
        live_host: str = typer.Option(
            "127.0.0.1", "--live-host", help="Live view address (a warning if not loopback)."
        ),
        live_port: int = typer.Option(8765, "--live-port", help="Live view port (0: any free port)."),
    ) -> None:
        """Feed a log's sensors back through the controller (see `--check`)."""
        from amosctl.app.replay import ReplayRequest, replay
        from amosctl.commands.render import key_value_table, print_json, stdout_console
        from amosctl.commands.run import live_announcer

        if check and (loop or start_offset > 0):
            raise ConfigError(
                "--check replays the whole log from its first step; drop --loop / --start-offset",
                field="--check",
            )
        request = ReplayRequest(
            log, fast=fast or check, rate=rate, start_offset_s=start_offset, loop=loop, tolerance=tolerance,
            live=live, live_host=live_host, live_port=live_port,
        )  # fmt: skip
        report = replay(request, on_live=live_announcer(live_host) if live else None)
        if json_out:
            print_json(report.as_dict())
        else:
            title = "replay" + (" --check" if check else "")
            stdout_console().print(key_value_table(title, table_rows(report.as_dict())))
        if check and not report.reproduced:
            raise AmosError(
                f"replay diverged from the recording at step {report.first_divergent_step} "
                f"(max |diff| {report.max_abs_diff:.3g})",
                exit_code=1,
            )
