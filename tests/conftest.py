"""Makes the shared test helpers (``cli_helpers``, ``gl_helpers``) importable (tests run with importlib
mode), and registers the ``gl`` marker: a test that renders the simulator's camera needs a GL library."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "gl: renders the simulator camera; skipped, saying why, where no Mesa GL library exists"
    )


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("gl") is not None:
        from gl_helpers import require_gl

        require_gl()
