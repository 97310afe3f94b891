"""The one error type of the log layer."""

from __future__ import annotations

from pathlib import Path

from amosctl.errors import AmosError


class LogError(AmosError):
    """A log file cannot be written, or is corrupt, truncated, hostile or not an amosctl log.

    The message names the file and what is wrong (and where, as a byte offset, when it applies).
    """

    def __init__(self, file: str | Path, message: str, *, offset: int | None = None) -> None:
        self.file = str(file)
        self.offset = offset
        where = f" (at byte {offset})" if offset is not None else ""
        super().__init__(f"{self.file}: {message}{where}")
