"""MCAP logs of a run: writing (:class:`LogWriter`), the one hardened reader (:func:`open_log`) and
salvage of a killed run's log (:func:`recover`).

Layout and number encoding: :mod:`amosctl.runtime.log.schemas`. Tunables: :mod:`amosctl.runtime.log.config`.
Importing this package does not import ``mcap`` or ``cv2``; they load when a log is written or read.
"""

from __future__ import annotations

from amosctl.runtime.log.config import LogConfig, ReaderLimits
from amosctl.runtime.log.errors import LogError
from amosctl.runtime.log.reader import (
    Damage,
    LogReader,
    LogSummary,
    RecordedEvent,
    RecordedFrame,
    RecordedStep,
    open_log,
)
from amosctl.runtime.log.recover import RecoveryReport, recover
from amosctl.runtime.log.writer import LogWriter, active_path

__all__ = [
    "Damage",
    "LogConfig",
    "LogError",
    "LogReader",
    "LogSummary",
    "LogWriter",
    "ReaderLimits",
    "RecordedEvent",
    "RecordedFrame",
    "RecordedStep",
    "RecoveryReport",
    "active_path",
    "open_log",
    "recover",
]
