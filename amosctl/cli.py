"""The ``amosctl`` command line: one typer app, one small module per command under
:mod:`amosctl.commands`.

Each command module exposes ``register(app)``; this file only composes them and turns every
:class:`~amosctl.errors.AmosError` into a clear message and an exit code, with no traceback.
Heavy libraries (mujoco, cv2, sklearn) are imported inside the commands, so ``--help`` stays fast.
"""

from __future__ import annotations

import re
import sys
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption
from typer.exceptions import TyperException  # base of typer's usage errors (typer >= 0.29 has no click)

from amosctl import __version__
from amosctl.commands import COMMAND_MODULES
from amosctl.errors import AmosError

_TYPE_NAMES = {"str": "TEXT", "int": "INTEGER", "float": "FLOAT", "path": "PATH"}
"""Help metavars by typer's type label, the names click shows (``--seed INTEGER``)."""


def _option_metavar(option: TyperOption) -> str | None:
    """What the help shows after an option: nothing for a flag, ``TEXT``/``FLOAT``/... for a value (a
    repeatable option shows its element type), typer's own ``a|b`` for a choice."""
    if option.metavar is not None:
        return option.metavar
    if option.is_flag:
        return ""
    if option.type_descriptor.is_choice:
        return None
    label = option.display_type_rich(None)  # type: ignore[arg-type]  # only a choice reads the context
    inner = re.sub(r"^<(?:list\[)?(\w+)\]?(?: range)?>$", r"\1", label or "")
    return _TYPE_NAMES.get(inner.lower(), inner.upper()) or None


def _argument_metavar(argument: TyperArgument) -> str:
    """An argument's name as the usage line and the help show it: ``LOG``, ``IMAGES...``."""
    if argument.metavar is not None:
        return argument.metavar
    return (argument.name or "").upper() + ("..." if argument.nargs != 1 else "")


def _set_metavars(params: list[Any]) -> None:
    for param in params:
        if isinstance(param, TyperArgument):
            param.metavar = _argument_metavar(param)
        elif isinstance(param, TyperOption):
            param.metavar = _option_metavar(param)


def _flowed(text: str | None) -> str | None:
    """Help text whose paragraphs are one line each, so rich wraps them to the terminal: typer >= 0.29
    keeps a docstring's line breaks after the first paragraph, which at 80 columns leaves a short line
    at every break of the source. A paragraph starting with ``\\b`` keeps its lines (click's marker)."""
    if text is None:
        return None
    paragraphs = inspect_cleandoc(text).split("\n\n")
    return "\n\n".join(p if p.startswith("\b") else " ".join(p.split("\n")) for p in paragraphs)


def inspect_cleandoc(text: str) -> str:
    """``inspect.cleandoc`` (a docstring's indentation removed), imported late: ``--help`` stays fast."""
    import inspect

    return inspect.cleandoc(text)


class _ClickLikeHelp:
    """What a command and a group share: the help text flowed into paragraphs, click's metavars on the
    options, and ``--help`` shown without a type."""

    help: str | None
    params: list[Any]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.help = _flowed(self.help)
        _set_metavars(self.params)

    def get_help_option(self, ctx: Any) -> TyperOption | None:
        option = super().get_help_option(ctx)  # type: ignore[misc]
        if option is not None:
            option.metavar = ""
        return option


class HelpCommand(_ClickLikeHelp, TyperCommand):
    """A typer command whose help reads like click's: flags show no ``<bool>``, values ``TEXT``/``FLOAT``
    rather than ``<str>``/``<float>``, arguments ``LOG`` rather than ``{log}`` in the usage line
    (typer >= 0.29, without click, renders metavars itself), and paragraphs that wrap to the terminal."""

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if isinstance(param, TyperArgument):
                name = _argument_metavar(param)
                pieces.append(name if param.required else f"[{name}]")
            else:
                pieces.extend(param.get_usage_pieces(ctx))
        return pieces


class HelpGroup(_ClickLikeHelp, TyperGroup):
    """A command group with :class:`HelpCommand`'s help: its own options and ``--help`` without
    ``<bool>``, its help text wrapped to the terminal."""


def _use_help_classes(typer_app: typer.Typer) -> None:
    """Build every command of ``typer_app`` (and of its groups) with :class:`HelpCommand` /
    :class:`HelpGroup`, unless a command asked for a class of its own."""
    for info in typer_app.registered_commands:
        if info.cls in (None, TyperCommand):  # typer's default, filled in by app.command()
            info.cls = HelpCommand
    for group in typer_app.registered_groups:
        if not isinstance(group.cls, type) or group.cls is TyperGroup:
            group.cls = HelpGroup
        if group.typer_instance is not None:
            _use_help_classes(group.typer_instance)


app = typer.Typer(
    name="amosctl",
    cls=HelpGroup,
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
_use_help_classes(app)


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
