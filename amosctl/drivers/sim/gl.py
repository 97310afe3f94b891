"""Which offscreen GL library the camera can use, decided without importing MuJoCo.

MuJoCo's own ``__init__`` imports the GL backend that ``MUJOCO_GL`` names, and with ``MUJOCO_GL=osmesa``
on a machine without libOSMesa that import dies inside PyOpenGL with an ``AttributeError`` its guard
(which catches only ``ImportError``) lets through: ``import mujoco`` fails, and every simulator run with
it, even one that never renders. :func:`import_mujoco_safely` imports MuJoCo with its GL import switched
off when the requested library is absent, so only the camera (:mod:`amosctl.drivers.sim.camera`) needs
it, and the camera names the missing library (:func:`missing_library`). See
docs/simulator.md#headless-camera-without-its-library.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

GL_LIBRARIES = {"egl": ("EGL", "libegl1 libegl-mesa0 libgl1-mesa-dri"), "osmesa": ("OSMesa", "libosmesa6")}
"""backend -> (the ``ctypes.util.find_library`` name, the Debian packages that bring it)."""


def requested_backend() -> str | None:
    """The backend ``MUJOCO_GL`` forces (``egl`` or ``osmesa``), or None when it forces neither."""
    value = os.environ.get("MUJOCO_GL", "").lower().strip()
    return value if value in GL_LIBRARIES else None


def missing_library(backend: str) -> str | None:
    """None when ``backend``'s library can be found here; else a message naming it and its packages."""
    name, packages = GL_LIBRARIES[backend]
    if ctypes.util.find_library(name) is not None:
        return None
    return f"{backend} needs lib{name}, which is not installed (apt-get install {packages})"


def import_mujoco_safely() -> None:
    """Import MuJoCo now if ``MUJOCO_GL`` forces a backend whose library is missing, with MuJoCo's GL
    import off (``MUJOCO_GL`` is restored at once, so the camera still sees what was asked for); else do
    nothing (MuJoCo is imported where it is used, keeping ``--help`` fast)."""
    backend = requested_backend()
    if backend is None or "mujoco" in sys.modules or missing_library(backend) is None:
        return
    requested = os.environ["MUJOCO_GL"]
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401 - imported for its side effect: it is cached, GL-free, for every user
    finally:
        os.environ["MUJOCO_GL"] = requested
