"""`amosctl recover BROKEN.mcap -o FIXED.mcap`: salvage a log whose run did not finish."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("recover")(recover_command)


def recover_command(
    broken: Path = typer.Argument(
        ..., metavar="BROKEN.mcap", help="The damaged log, e.g. a killed run's RUN.mcap.active."
    ),
    output: Path | None = typer.Option(
        None, "-o", "--output", help="Where to write the salvaged log (default: NAME.recovered.mcap)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the report as one JSON object."),
    force: bool = typer.Option(
        False, "--force", help="Replace an existing output even if it is not an amosctl log."
    ),
) -> None:
    """Salvage a damaged log (killed run, no footer): every valid record up to the first damage, into a
    complete log."""
    import json

    from amosctl.app.recover import default_recovered_path, recover
    from amosctl.commands.render import key_value_table, stdout_console

    out = output or default_recovered_path(broken)
    report = recover(broken, out, force=force)
    if as_json:
        typer.echo(json.dumps(report.to_dict()))
        return
    last = "-" if report.last_good_t is None else f"{report.last_good_t:.3f} s"
    if report.input_complete:
        complete = "yes (nothing lost)"
    else:
        complete = "no (no valid footer)" if report.damage is None else "no (damaged: see damage)"
    rows = [
        ("input_complete", complete),
        ("steps", str(report.steps)),
        ("messages", str(report.messages)),
        ("last_good_t", last),
        ("bytes_kept", f"{report.bytes_kept} of {report.bytes_total}"),
        ("bytes_dropped", str(report.bytes_dropped)),
        ("damage", "-" if report.damage is None else f"{report.damage} (at byte {report.damage_offset})"),
    ]
    stdout_console().print(key_value_table(f"recovered {broken} -> {out}", rows))
