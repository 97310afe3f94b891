"""Options several commands share, defined once so their name, default and help text agree."""

from __future__ import annotations

from typing import Any

import typer

BODY_HELP = "Body: a shipped name or a path to a body file (default: the profile's, amos2)."
"""``--body``'s help on every command that builds a body from a profile; resolved by
:func:`amosctl.app.compose.resolve_body` (``--body``, else the profile's ``[run] body``, else amos2)."""
BODY_HELP_NO_PROFILE = "Body: a shipped name or a path to a body file (default: amos2)."
"""``--body``'s help on a command that reads no profile (the body is ``--body``, else amos2)."""


def body_option(*, profile: bool = True) -> Any:
    """``--body NAME|PATH``, None when not given (docs/bodies.md); ``profile``: the command reads a
    profile, whose ``[run] body`` is then the default."""
    return typer.Option(None, "--body", help=BODY_HELP if profile else BODY_HELP_NO_PROFILE)


ALLOW_PORT_URL_HELP = (
    "Let the port be any pyserial URL (socket://, spy://, ...), not only a device or loop://."
)
"""``--allow-port-url``'s help on every command that opens a serial port (docs/limits.md#serial-ports)."""


def allow_port_url_option() -> Any:
    """``--allow-port-url``: the port may be any pyserial URL, not only a device path or loop://."""
    return typer.Option(False, "--allow-port-url", help=ALLOW_PORT_URL_HELP)
