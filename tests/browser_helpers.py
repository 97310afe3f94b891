"""Whether this machine has a headless Chromium, for the tests that open a page in a real browser.

Like :mod:`tests.gl_helpers`: Chromium is a system package (Debian's ``chromium``), so a test that needs
it says so and is skipped, with the reason in pytest's summary, where it is absent. ``.ci/run`` installs it
and runs with ``CI=true``, and there a missing browser fails the test instead of hiding a broken install.
"""

from __future__ import annotations

import shutil

import pytest
from gl_helpers import in_ci

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
"""Executable names tried, in order."""


def find_chromium() -> str | None:
    """The path of the first browser of :data:`BROWSERS` on PATH, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def require_chromium() -> str:
    """The browser's path; skip (outside CI) or fail (in CI) when there is none."""
    path = find_chromium()
    if path is not None:
        return path
    why = (
        "no headless Chromium on this machine (apt-get install chromium): "
        "the report page is not checked in a browser"
    )
    if in_ci():
        pytest.fail(f"CI must check the report page, but there is {why}")
    pytest.skip(why)
