"""Rich progress bars and warnings for the app layer's callbacks (:mod:`amosctl.app.callbacks`).

The app reports ``(stage, done, total)`` and ``(summary, detail)``; these turn them into one bar per
stage and a yellow line, on the console the command chose (stderr when stdout carries ``--json``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

if TYPE_CHECKING:
    from amosctl.app.callbacks import ProgressFn, WarningFn


@contextmanager
def progress_bars(console: Console, *, transient: bool = False) -> Iterator[ProgressFn]:
    """A progress callback drawing one bar per stage (created when the stage is first reported).

    The display starts with the first report, so a use case that fails during its checks prints nothing
    but its error."""
    columns = (TextColumn("{task.description:<22}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    bars = Progress(*columns, console=console, transient=transient)
    tasks: dict[str, TaskID] = {}

    def report(stage: str, done: int, total: int) -> None:
        if not tasks:
            bars.start()
        if stage not in tasks:
            tasks[stage] = bars.add_task(escape(stage), total=total)
        bars.update(tasks[stage], completed=done, total=total)

    try:
        yield report
    finally:
        if tasks:
            bars.stop()


def warn_to(console: Console) -> WarningFn:
    """A warning callback printing ``summary`` in yellow, then ``detail`` (both as text, not markup)."""

    def warn(summary: str, detail: str | None) -> None:
        tail = f" {escape(detail)}" if detail else ""
        console.print(f"[yellow]{escape(summary)}[/yellow]{tail}")

    return warn
