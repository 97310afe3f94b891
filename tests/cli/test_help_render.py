"""How ``--help`` and the result tables render: no typer type labels where click showed none (``<bool>``
on a flag, ``{log}`` in a usage line), paragraphs that wrap to an 80-column terminal, lists as text, and
JSON figures rounded like ``run --json`` (amosctl/cli.py, amosctl/commands/render.py)."""

from __future__ import annotations

import json
import re

import typer
from typer.testing import CliRunner

from amosctl.cli import app


def _paths(group: object, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    found = [path]
    for name, sub in getattr(group, "commands", {}).items():
        found += _paths(sub, (*path, name))
    return found


def _help(path: tuple[str, ...], columns: int = 250) -> str:
    result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": str(columns)})
    assert result.exit_code == 0, (path, result.output)
    return result.output


def test_flags_show_no_bool_and_values_show_click_type_names() -> None:
    text = _help(("run",))
    assert "<bool>" not in text and "<str>" not in text and "<list[str]>" not in text
    assert re.search(r"--realtime\s+Pace the simulator", text)
    assert re.search(r"--seed\s+INTEGER", text) and re.search(r"--damage\s+TEXT", text)
    for path in _paths(typer.main.get_command(app)):
        assert "<bool>" not in _help(path), path  # --help, --json, --force, --version: flags everywhere


def test_usage_lines_name_arguments_in_capitals_without_braces() -> None:
    assert re.search(r"Usage: amosctl replay \[OPTIONS\] LOG\s*$", _help(("replay",)), re.MULTILINE)
    assert "Usage: amosctl classify-terrain [OPTIONS] IMAGES..." in _help(("classify-terrain",))
    for path in _paths(typer.main.get_command(app)):
        usage = next(line for line in _help(path).splitlines() if "Usage:" in line)
        assert "{" not in usage, (path, usage)


def test_every_help_fits_80_columns_and_paragraphs_are_not_ragged() -> None:
    """rich keeps every line within the width; what was wrong was the description: typer kept the
    docstring's own line breaks, so mboard-sim's paragraph had a half-empty line at each of them."""
    for path in _paths(typer.main.get_command(app)):
        lines = _help(path, 80).splitlines()
        assert all(len(line) <= 80 for line in lines), path
        top = lines[: next(i for i, line in enumerate(lines) if line.startswith("╭"))]
        paragraph: list[str] = []
        for line in [*top, ""]:
            if line.strip():
                paragraph.append(line.rstrip())
                continue
            assert all(len(line) >= 60 for line in paragraph[:-1]), (path, paragraph)
            paragraph = []
    text = " ".join(_help(("mboard-sim",), 80).split())
    assert "Runs until Ctrl-C (or a fault option closes the port)" in text


def test_the_run_summary_shows_a_list_as_text_not_a_python_repr() -> None:
    from rich.console import Console

    from amosctl.commands.render import fmt
    from amosctl.commands.run import summary_table

    console = Console(width=120, record=True)
    console.print(summary_table({"damage": ["R2.CTr=limp@5", "R2.FTi=limp@5"], "faults": 0}))
    text = console.export_text()
    assert re.search(r"damage\s+│\s+R2\.CTr=limp@5, R2\.FTi=limp@5", text) and "['" not in text
    assert fmt([]) == "none" and fmt((0.123456, None)) == "0.1235, -"


def test_sim_check_json_rounds_its_figures() -> None:
    from amosctl.app.sim_check import sim_check

    data = sim_check("flat", 0.5).as_dict()
    floats = {k: v for k, v in data.items() if isinstance(v, float)}
    assert {"distance_m", "energy_j", "roll_deg", "real_time_factor"} <= set(floats)
    for key, value in floats.items():
        assert len(repr(value).partition(".")[2]) <= 4, (key, value)
    assert json.loads(json.dumps(data)) == data
