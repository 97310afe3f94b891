"""The ``amosctl`` command line: one typer app, one small module per command under
:mod:`amosctl.commands`.

Each command module exposes ``register(app)``; this file only composes them and turns every
:class:`~amosctl.errors.AmosError` into a clear message and an exit code, with no traceback.
Heavy libraries (mujoco, cv2, sklearn) are imported inside the commands, so ``--help`` stays fast.
"""

from __future__ import annotations

import sys

import typer
from rich.console import Console
from rich.markup import escape
from typer.exceptions import TyperException  # base of typer's usage errors (typer >= 0.29 has no click)

from amosctl import __version__
from amosctl.commands import COMMAND_MODULES
from amosctl.errors import AmosError

app = typer.Typer(
    name="amosctl",
    help=(
        "Run an AMOS II-like hexapod with the adaptive neural locomotion controller of Manoonpong et al. "
        "(2013): on the MuJoCo simulator (default), on the real robot over the MBoard serial board, or "
        "on a recorded log."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"amosctl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """amosctl: adaptive neural locomotion for AMOS II-like hexapods."""


for _module in COMMAND_MODULES:
    _module.register(app)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script: run the app, map errors to messages and exit codes."""
    err = Console(stderr=True)
    command = typer.main.get_command(app)
    try:
        command.main(args=argv, prog_name="amosctl", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except TyperException as exc:
        exc.show()
        sys.exit(getattr(exc, "exit_code", 2))
    except (typer.Abort, KeyboardInterrupt):
        err.print("[yellow]interrupted[/yellow]")
        sys.exit(130)
    except AmosError as exc:
        err.print(f"[bold red]error:[/bold red] {escape(exc.message)}", highlight=False, markup=True)
        sys.exit(exc.exit_code)
    sys.exit(0)
