"""Cheap cell functions for the sweep's tests: they run in pool workers, so they live in a module."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from amosctl.experiments.sweep import Cell


def square(cell: Cell, workdir: Path) -> dict[str, Any]:
    """``x * x`` and the seed; writes a file into its working folder."""
    (workdir / "note.txt").write_text(f"{cell.label()}\n")
    x = float(cell.get("x", 0.0) or 0.0)
    return {"y": x * x, "seed": cell.seed, "pair": (1, 2)}


def fail_on_three(cell: Cell, workdir: Path) -> dict[str, Any]:
    """Fails for x == 3, else :func:`square`."""
    if cell.get("x") == 3:
        raise ValueError("x may not be 3")
    return square(cell, workdir)


def slow(cell: Cell, workdir: Path) -> dict[str, Any]:
    """Sleeps ``s`` seconds (a cell Ctrl-C can land in); the pid that ran it."""
    time.sleep(float(cell.get("s", 0.2) or 0.2))
    return {"x": cell.get("x"), "pid": os.getpid()}


def not_json(cell: Cell, workdir: Path) -> dict[str, Any]:
    """A result JSON cannot hold."""
    return {"bad": float("nan")}


def interrupt_on_two(cell: Cell, workdir: Path) -> dict[str, Any]:
    """Ends as Ctrl-C would for x == 2, else :func:`square`."""
    if cell.get("x") == 2:
        raise KeyboardInterrupt
    return square(cell, workdir)


def die_on_two(cell: Cell, workdir: Path) -> dict[str, Any]:
    """The worker process dies (as in a crash of native code) for x == 2, else :func:`slow`."""
    if cell.get("x") == 2:
        os._exit(70)
    return slow(cell, workdir)
