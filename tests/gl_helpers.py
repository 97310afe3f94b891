"""Which offscreen GL libraries this machine has, for the tests that render the simulator's camera.

The README promises a green suite on a machine with Python and pip only, but Mesa's EGL and OSMesa are
system packages (``libegl1 libegl-mesa0 libgl1-mesa-dri``, ``libosmesa6``). A test that needs one says so
and is skipped, with the reason in pytest's summary, where the library is absent. ``.ci/run`` installs both
and runs with ``CI=true``, and there a missing library fails the test instead of hiding a broken install.
"""

from __future__ import annotations

import ctypes.util
import os

import pytest

GL_LIBRARIES = {"egl": ("EGL", "libegl1 libegl-mesa0 libgl1-mesa-dri"), "osmesa": ("OSMesa", "libosmesa6")}
"""backend -> (the ``ctypes.util.find_library`` name, the Debian packages that bring it)."""


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def missing(backends: tuple[str, ...]) -> str | None:
    """None when one of ``backends`` has its library here; else why not (names the packages)."""
    if any(ctypes.util.find_library(GL_LIBRARIES[b][0]) is not None for b in backends):
        return None
    names = " or ".join(f"lib{GL_LIBRARIES[b][0]}" for b in backends)
    packages = " / ".join(GL_LIBRARIES[b][1] for b in backends)
    return f"no {names} on this machine (apt-get install {packages}): camera rendering is not checked here"


def require_gl(*backends: str) -> None:
    """Skip (outside CI) or fail (in CI) unless one of ``backends`` (default: any) can be loaded."""
    why = missing(backends or tuple(GL_LIBRARIES))
    if why is None:
        return
    if in_ci():
        pytest.fail(f"CI must check the camera, but there is {why}")
    pytest.skip(why)
