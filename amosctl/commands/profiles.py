"""``amosctl profiles list | show NAME | validate PATH``: the shipped profiles and checking your own.

``show`` prints the complete, resolved profile (every default filled in, the ``extends`` chain merged) as
TOML, so it can be copied into a new file; ``--json`` prints it as JSON. ``validate`` exits 0 for a valid
profile and 2 with the file, key and allowed range for an invalid one.
"""

from __future__ import annotations

import json

import typer


def register(app: typer.Typer) -> None:
    """Add the ``profiles`` command group to ``app``."""
    group = typer.Typer(help="List, show and validate profiles (profiles/*.toml).", no_args_is_help=True)

    @group.command("list")
    def list_cmd(json_out: bool = typer.Option(False, "--json", help="Print as JSON.")) -> None:
        """List the shipped profiles with their description."""
        from rich.console import Console
        from rich.table import Table

        from amosctl import paths
        from amosctl.profile import load_profile

        rows = []
        for name in paths.list_named("profiles"):
            loaded = load_profile(name)
            p = loaded.profile
            rows.append(
                {
                    "name": name,
                    "extends": loaded.chain[-2].stem if len(loaded.chain) > 1 else None,
                    "gait": p.walk.gait,
                    "world": p.run.world,
                    "description": p.description,
                }
            )
        if json_out:
            typer.echo(json.dumps(rows, indent=2))
            return
        table = Table(title="profiles")
        for col in ("name", "extends", "gait", "world", "description"):
            table.add_column(col)
        for r in rows:
            table.add_row(*(str(r[c] or "") for c in ("name", "extends", "gait", "world", "description")))
        Console().print(table)

    @group.command("show")
    def show_cmd(
        name: str = typer.Argument(..., help="A shipped profile name or a path."),
        json_out: bool = typer.Option(False, "--json", help="Print as JSON."),
    ) -> None:
        """Print the complete resolved profile (defaults filled in, extends merged)."""
        from amosctl.profile import load_profile
        from amosctl.tomlconfig import dumps

        loaded = load_profile(name)
        data = loaded.profile.model_dump(mode="json")
        if json_out:
            typer.echo(json.dumps(data, indent=2))
            return
        chain = " <- ".join(p.name for p in reversed(loaded.chain))
        typer.echo(f"# profile {loaded.name}: {chain}\n# {loaded.profile.description}\n")
        typer.echo(dumps(data).rstrip())

    @group.command("validate")
    def validate_cmd(path: str = typer.Argument(..., help="A profile file (or shipped name).")) -> None:
        """Check a profile; exit 2 naming the file, key and allowed range when it is invalid."""
        from amosctl.profile import load_profile

        loaded = load_profile(path)
        chain = " <- ".join(str(p) for p in reversed(loaded.chain))
        typer.echo(f"ok: {chain}")

    app.add_typer(group, name="profiles")
