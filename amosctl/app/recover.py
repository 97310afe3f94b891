"""Salvage a log whose run did not finish: the use case behind ``amosctl recover``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from amosctl.runtime.log.writer import ACTIVE_SUFFIX

if TYPE_CHECKING:
    from amosctl.runtime.log.recover import RecoveryReport


def default_recovered_path(broken: Path) -> Path:
    """``run.mcap.active`` or ``run.mcap`` -> ``run.recovered.mcap`` beside it."""
    stem = broken.name.removesuffix(ACTIVE_SUFFIX).removesuffix(".mcap")
    return broken.with_name(f"{stem}.recovered.mcap")


def recover(broken: str | Path, out: str | Path | None = None, *, force: bool = False) -> RecoveryReport:
    """Copy every valid record of ``broken`` up to the first damage into a complete log at ``out``
    (default :func:`default_recovered_path`); the report says what was kept and what was lost.

    ``out`` may replace an existing file only when it is an amosctl log, or with ``force``; a refused
    path raises :class:`~amosctl.outputs.OutputRefused` (exit 2) before anything is read."""
    from amosctl.runtime.log import recover as salvage

    broken = Path(broken)
    target = Path(out) if out is not None else default_recovered_path(broken)
    return salvage(broken, target, force=force, option="--output")
