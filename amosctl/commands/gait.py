"""``amosctl gait LOG``: the gait a logged run walked, measured from its foot contacts.

Per leg: duty factor, stride period, swing and stance durations, lift-off phase relative to R3 and extra
lift-offs (a foot unloading in stance); then the gait label (wave, tetrapod, caterpillar, tripod or
intermixed) with its within-group phase spread, and a gait diagram of the measured stance.
``--json`` prints the same as one JSON object.
"""

from __future__ import annotations

from pathlib import Path

import typer

_LEG_COLUMNS = {
    "duty_factor": "duty", "stride_steps": "stride", "stride_s": "stride s", "swing_steps": "swing",
    "stance_steps": "stance", "phase": "phase", "extra_liftoffs": "extra lift-offs",
}  # fmt: skip
"""JSON key -> column header (durations in steps)."""


def register(app: typer.Typer) -> None:
    """Add the ``gait`` command to ``app``."""
    app.command("gait")(gait_command)


def gait_command(
    log: Path = typer.Argument(..., metavar="LOG.mcap", help="A finished run's log."),
    skip: float | None = typer.Option(
        None, "--skip", help="Seconds to skip at the start (default: the controller's settle time)."
    ),
    until: float | None = typer.Option(None, "--until", help="Stop at this log time, s (default: the park)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
) -> None:
    """Measure duty factors, stride periods, leg phases and the gait label from a log's foot contacts."""
    from rich.table import Table

    from amosctl.app.gait import analyse_gait
    from amosctl.commands.render import fmt, gait_diagram, key_value_table, print_json, stdout_console
    from amosctl.robot import LEG_NAMES

    result = analyse_gait(log, skip_s=skip, until_s=until)
    data = result.as_dict()
    if as_json:
        print_json(data)
        return
    console = stdout_console()
    mi = "-" if result.mi is None else f"{result.mi:g}"
    summary = [
        ("label", data["label"]),
        ("nearest template", data["nearest"]),
        ("group spread", f"{fmt(data['group_spread'])} cycles (within-group lift-off spread)"),
        ("period", f"{data['period_steps']:.2f} steps ({data['period_s']:.3f} s)"),
        ("window", f"{data['start_t']:.2f} .. {data['end_t']:.2f} s, {data['steps']} steps"),
    ]
    console.print(key_value_table(f"gait of {log}, MI {mi}", summary))
    legs = Table(title="per leg (durations in steps)", title_justify="left")
    legs.add_column("leg", style="bold")
    for header in _LEG_COLUMNS.values():
        legs.add_column(header, justify="right")
    for name, leg in data["legs"].items():
        legs.add_row(name, *(fmt(leg[c]) for c in _LEG_COLUMNS))
    console.print(legs)
    fits = Table(title="gait templates (misfit = worst criterion / its tolerance; fits at <= 1)")
    for column in ("label", "groups", "spreads", "misfit", "fits"):
        fits.add_column(column)
    for t in data["templates"]:
        spreads = " ".join(fmt(s) for s in t["spreads"])
        fits.add_row(t["label"], " ".join(t["groups"]), spreads, fmt(t["misfit"]), fmt(t["fits"]))
    console.print(fits)
    phases = {name: leg["phase"] for name, leg in data["legs"].items()}
    console.print(
        gait_diagram(
            result.analysis.swing,
            LEG_NAMES,
            phases,
            period=result.analysis.period_steps,
            reference=result.analysis.reference,
            width=console.width,
            what="no foot contact",
        )
    )
