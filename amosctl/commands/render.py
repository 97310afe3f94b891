"""Rendering shared by the commands: one key/value result table, one number format, JSON output.

A command's ``--json`` output and its table use the same keys, so a script and a person read the same
names.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table


def fmt(value: object) -> str:
    """One value for a table cell: ``-`` for unknown, four significant digits for floats, ``k v, ...``
    for a mapping, ``a, b`` for a list (``none`` when empty: a list is known, so not ``-``), plain text
    otherwise; never a Python repr."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, Mapping):
        return ", ".join(f"{k} {fmt(v)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return ", ".join(fmt(v) for v in value) if value else "none"
    return str(value)


def key_value_table(title: str, rows: Mapping[str, Any] | Iterable[tuple[str, Any]]) -> Table:
    """A two-column table of ``key value`` rows. Keys and values are text, never rich markup (a path may
    contain ``[...]``); a value that is already a rich renderable string must be passed pre-escaped via
    :func:`markup_row`."""
    table = Table(title=escape(title), show_header=False, title_justify="left")
    table.add_column("key", style="bold")
    table.add_column("value")
    items = rows.items() if isinstance(rows, Mapping) else rows
    for key, value in items:
        if isinstance(value, _Markup):
            table.add_row(escape(key), value.text)
        else:
            table.add_row(escape(key), escape(fmt(value)))
    return table


class _Markup:
    """A cell value that is rich markup on purpose (coloured pass/FAIL marks)."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


def markup_row(text: str) -> _Markup:
    """Mark ``text`` as rich markup for :func:`key_value_table` (escape any user text inside it)."""
    return _Markup(text)


def print_json(data: Any) -> None:
    """One JSON document on stdout (indented, as every ``--json`` of amosctl)."""
    typer.echo(json.dumps(data, indent=2))


def stdout_console() -> Console:
    return Console()


def stderr_console() -> Console:
    return Console(stderr=True)


SWING_MARK = "█"
STANCE_MARK = "·"


def gait_diagram(
    swing: Any,
    legs: tuple[str, ...],
    phases: Mapping[str, float | None],
    *,
    period: float,
    reference: str,
    width: int,
    what: str = "swing",
) -> Table:
    """A text gait diagram of the last 1.5 periods (at least 20 steps) of ``swing`` (steps x legs bools),
    one row per leg with its phase, the way the paper's gait diagrams read (Figures 4 and A3); slow gaits
    squeeze several steps into one character so the diagram fits ``width``."""
    import math

    cols = max(10, width - 24)
    span = int(min(len(swing), max(1.5 * period, 20)))
    per_col = max(1, math.ceil(span / cols))  # slow gaits: one character per per_col steps
    span = min(len(swing), per_col * cols)
    span -= span % per_col
    recent = swing[-span:] if span else swing[:0]
    scale = f"1 character = {per_col} steps, " if per_col > 1 else ""
    table = Table(
        title=f"gait diagram, last {span} steps ({scale}{SWING_MARK} {what}, {STANCE_MARK} stance)",
        caption=f"phase = swing onset relative to {reference}, in cycles [0, 1)",
    )
    table.add_column("leg", style="bold")
    table.add_column("phase", justify="right")
    table.add_column("steps", no_wrap=True)
    for i, leg in enumerate(legs):
        cells = recent[:, i].reshape(-1, per_col).any(axis=1)
        row = "".join(SWING_MARK if s else STANCE_MARK for s in cells)
        phase = phases[leg]
        table.add_row(leg, "-" if phase is None else f"{phase:.3f}", row)
    return table
