"""The callbacks through which long use cases (training, capture, sim-check) report while they work.

The app layer never prints: a command turns these calls into progress bars and coloured warnings, a
notebook may pass ``tqdm`` updates or nothing at all.
"""

from __future__ import annotations

from collections.abc import Callable

ProgressFn = Callable[[str, int, int], None]
"""``on_progress(stage, done, total)``: ``done`` of ``total`` items of the named stage are finished.
A stage is reported first with ``done = 0``; ``total`` may grow while the stage runs."""

WarningFn = Callable[[str, "str | None"], None]
"""``on_warning(summary, detail)``: something the user should know that does not stop the use case,
e.g. ``("skipped unreadable image", "data/hard/x.png: not an image")``; ``detail`` may be None."""


def no_progress(stage: str, done: int, total: int) -> None:
    """The default progress callback: nothing."""


def no_warning(summary: str, detail: str | None) -> None:
    """The default warning callback: nothing (the result still lists what was skipped)."""
