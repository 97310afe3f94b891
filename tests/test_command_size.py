"""Commands only parse, call :mod:`amosctl.app` and render: no function in ``amosctl/commands/`` has a body
longer than 60 lines (a typer signature, however long, does not count)."""

from __future__ import annotations

import ast
from pathlib import Path

COMMANDS = Path(__file__).resolve().parents[1] / "amosctl" / "commands"
MAX_BODY_LINES = 60


def long_functions(source: str, limit: int = MAX_BODY_LINES) -> list[tuple[str, int]]:
    """(name, body lines) of every function, nested ones included, whose body is longer than ``limit``.

    A body runs from its first statement (docstring included) to its last line; the signature lines of
    functions nested in it (a typer command inside ``register``) do not count, nor do their decorators.
    """
    functions = [
        n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
    ]
    signatures: set[int] = set()
    for f in functions:
        first = min([f.lineno, *(d.lineno for d in f.decorator_list)])
        signatures.update(range(first, f.body[0].lineno))
    found = []
    for f in functions:
        lines = set(range(f.body[0].lineno, f.body[-1].end_lineno + 1))  # type: ignore[operator]
        body = len(lines - signatures)
        if body > limit:
            found.append((f.name, body))
    return found


def test_the_checker_sees_a_long_body_and_ignores_a_long_signature() -> None:
    long_body = "def f():\n" + "    x = 1\n" * 61
    long_signature = "def g(\n" + "    a: int = 1,\n" * 80 + "):\n    return a\n"
    nested = "def register(app):\n    @app.command()\n" + "".join(
        f"    {line}\n" for line in long_signature.splitlines()
    )
    assert long_functions(long_body) == [("f", 61)]
    assert long_functions(long_signature) == []
    assert long_functions(nested) == []


def test_no_command_function_is_longer_than_60_lines() -> None:
    offenders = {
        f"{path.name}:{name}": lines
        for path in sorted(COMMANDS.glob("*.py"))
        for name, lines in long_functions(path.read_text(encoding="utf-8"))
    }
    assert offenders == {}, f"move the logic into amosctl.app: {offenders}"
