"""``--help``: square brackets an option's help mentions (``[mboard]``, ``[@S]``) are shown, not eaten as
rich markup."""

from __future__ import annotations

import re

import typer
from typer.testing import CliRunner

from amosctl.cli import app


def _commands(group: object, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], object]]:
    found = [(path, group)]
    for name, sub in getattr(group, "commands", {}).items():
        found += _commands(sub, (*path, name))
    return found


def test_bracketed_words_in_option_help_appear_in_the_rendered_help() -> None:
    checked = 0
    for path, command in _commands(typer.main.get_command(app)):
        tokens = []
        for param in getattr(command, "params", []):
            text = (getattr(param, "help", None) or "").replace("\\[", "[")
            tokens += re.findall(r"\[[^\]\s]+\]", text)
        if not tokens:
            continue
        result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "250"})
        assert result.exit_code == 0, result.output
        for token in tokens:
            assert token in result.output, (path, token)
            checked += 1
    assert checked >= 5  # run --damage, calibrate --mi/--world, mboard-check/-sim --profile
