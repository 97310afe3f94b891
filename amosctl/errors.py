"""The error types a user may see.

Every error that reaches the CLI is an :class:`AmosError`: it carries a message written for the user and
the process exit code. The CLI prints the message without a traceback; anything else is a bug.
"""

from __future__ import annotations

from pathlib import Path


def cap_allowed(allowed: str, limit: int | None = None) -> str:
    """An "allowed" list ("a, b, c, ...") cut to its first ``limit`` items and a count of the rest.

    A profile may name tens of thousands of gaits; an error that listed all of them would take longer to
    print than the run it stops, and help nobody (docs/limits.md#configuration-files).
    """
    from amosctl.limits import MAX_ALLOWED_LISTED

    limit = MAX_ALLOWED_LISTED if limit is None else limit
    if allowed.count(", ") < limit:
        return allowed
    items = allowed.split(", ")
    return ", ".join(items[:limit]) + f", ... (and {len(items) - limit} more)"


class AmosError(Exception):
    """An error with a user-facing message and an exit code."""

    exit_code: int = 1

    def __init__(self, message: str, *, exit_code: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        if exit_code is not None:
            self.exit_code = exit_code

    def __str__(self) -> str:
        return self.message


class ConfigError(AmosError):
    """A configuration file (profile, world, mission, calibration) or value is invalid.

    The message names the file, the field (a dotted key such as ``controller.cpg.mi``) and, where there is
    one, the allowed range. Exit code 2, as for a usage error.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        field: str | None = None,
        allowed: str | None = None,
    ) -> None:
        self.reason = message
        """What is wrong, without the file, the field and the allowed range (to restate the error for
        another name of the same value, e.g. the command-line option that gave it)."""
        self.file = str(file) if file is not None else None
        self.field = field
        self.allowed = cap_allowed(allowed) if allowed is not None else None
        parts = []
        if self.file:
            parts.append(self.file)
        if field:
            parts.append(field)
        head = ": ".join(parts)
        text = f"{head}: {message}" if head else message
        if self.allowed:
            text += f" (allowed: {self.allowed})"
        super().__init__(text)
