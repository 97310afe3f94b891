"""The import rules of the design sketch (architecture.md: rooms and what each may import), on the source.

Every ``import`` / ``from ... import`` in ``amosctl/`` (also inside functions) is parsed with :mod:`ast`;
relative imports are resolved against the importing module. A rule is a package prefix of the importer and
the module prefixes it must never import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1] / "amosctl"

CONCRETE_DRIVERS = ("amosctl.drivers.sim", "amosctl.drivers.mboard", "amosctl.drivers.replay")
CLI = ("amosctl.cli", "amosctl.commands")

# (importer prefix, exempt importer prefixes, forbidden module prefixes, why)
RULES: tuple[tuple[str, tuple[str, ...], tuple[str, ...], str], ...] = (
    (
        "amosctl.runtime.controller",
        (),
        ("amosctl.drivers", *CLI, "amosctl.runtime.log", "logging", "serial", "mujoco", "cv2", "asyncio",
         "time", "threading"),
        "the controller is a pure function of state and input: no drivers, CLI, logging, I/O or clocks",
    ),
    (
        "amosctl.runtime",
        ("amosctl.runtime.controller",),
        (*CONCRETE_DRIVERS, *CLI),
        "the loop, profiles and log know only the driver contract, never a concrete driver or the CLI",
    ),
    (
        "amosctl.drivers",
        (),
        ("amosctl.runtime.controller", *CLI),
        "drivers are bodies behind one contract: no controller, no CLI",
    ),
    (
        "amosctl.terrain",
        (),
        ("amosctl.drivers", "amosctl.runtime.loop", *CLI),
        "the terrain classifier runs off-loop and knows no body",
    ),
    (
        "amosctl",
        ("amosctl.cli", "amosctl.commands", "amosctl.__main__"),
        CLI,
        "nothing imports the CLI except cli.py, python -m amosctl and the command modules among themselves",
    ),
)  # fmt: skip


def _module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``; ``from a import b`` yields a and a.b."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join([*base_parts, node.module] if node.module else base_parts)
            else:
                base = node.module or ""
            found.append((node.lineno, base))
            found.extend((node.lineno, f"{base}.{alias.name}") for alias in node.names)
    return found


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations(root: Path = PACKAGE_ROOT) -> list[str]:
    """Every broken rule as ``file:line importer -> module (why)``."""
    broken: list[str] = []
    for path in sorted(root.rglob("*.py")):
        module = _module_name(path, root)
        imports = imported_modules(path.read_text(encoding="utf-8"), module, path.name == "__init__.py")
        for importer, exempt, forbidden, why in RULES:
            if not _within(module, importer) or any(_within(module, e) for e in exempt):
                continue
            for line, name in imports:
                if any(_within(name, f) for f in forbidden):
                    broken.append(f"{path.relative_to(root.parent)}:{line} {module} -> {name} ({why})")
    return sorted(set(broken))


def test_the_package_keeps_the_import_rules() -> None:
    assert violations() == []


@pytest.mark.parametrize(
    ("relpath", "line", "rule_word"),
    [
        ("runtime/controller/cpg.py", "import time", "clocks"),
        ("runtime/controller/cpg.py", "from ..log import LogWriter", "logging"),
        ("runtime/loop.py", "from amosctl.drivers.sim import SimDriver", "concrete driver"),
        ("drivers/replay.py", "from amosctl.runtime.controller import Controller", "no controller"),
        ("terrain/online.py", "import amosctl.runtime.loop", "knows no body"),
        ("profile.py", "from amosctl.commands import run", "nothing imports the CLI"),
    ],
)
def test_a_violation_is_reported(tmp_path: Path, relpath: str, line: str, rule_word: str) -> None:
    """A copy of the package with one forbidden import added fails the check, naming file and rule."""
    import shutil

    copy = tmp_path / "amosctl"
    shutil.copytree(PACKAGE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    target = copy / relpath
    target.write_text(target.read_text(encoding="utf-8") + f"\n\ndef _bad() -> None:\n    {line}\n")
    found = violations(copy)
    assert len(found) >= 1
    assert all(relpath in v for v in found), found
    assert any(rule_word in v for v in found), found


def test_cli_and_commands_may_import_each_other() -> None:
    """The exemption is real: cli.py imports amosctl.commands and that is not reported."""
    cli_imports = [
        n for _, n in imported_modules((PACKAGE_ROOT / "cli.py").read_text(), "amosctl.cli", False)
    ]
    assert any(_within(n, "amosctl.commands") for n in cli_imports)
    assert not any("amosctl/cli.py" in v for v in violations())
