"""The terrain camera: headless offscreen rendering on the CPU (Mesa llvmpipe).

Backends: EGL first, OSMesa as the fallback (``CameraConfig.backend`` or ``MUJOCO_GL`` can force one).
Shadows, site markers and ray decorations are off: they cost 10-50x per frame and are not what a real
camera sees. A GL context must never cross a ``fork()`` (it deadlocks): the renderer remembers the
process that created it and refuses to render in any other one.
"""

from __future__ import annotations

import os
import sys

import mujoco
import numpy as np

from amosctl.drivers.base import DriverError
from amosctl.drivers.sim.config import CameraConfig
from amosctl.drivers.sim.gl import missing_library


def _context(backend: str, width: int, height: int) -> tuple[object, str]:
    """A current GL context of ``backend`` ('egl' or 'osmesa')."""
    if backend == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.osmesa import GLContext
    ctx = GLContext(width, height)
    ctx.make_current()
    return ctx, backend


def _open_context(choice: str, width: int, height: int) -> tuple[object, str]:
    forced = os.environ.get("MUJOCO_GL", "").lower().strip()
    by_env = choice == "auto" and forced in ("egl", "osmesa")
    if by_env:
        choice = forced
    order = ["egl", "osmesa"] if choice == "auto" else [choice]
    errors = []
    for backend in order:
        absent = missing_library(backend)
        if absent is not None:
            errors.append(absent)  # trying it would fail deep in PyOpenGL, with a message naming nothing
            continue
        try:
            if backend == "osmesa" and os.environ.get("PYOPENGL_PLATFORM", "osmesa") != "osmesa":
                # PyOpenGL fixed its platform when EGL was tried; start it afresh for OSMesa
                for mod in [m for m in sys.modules if m == "OpenGL" or m.startswith("OpenGL.")]:
                    del sys.modules[mod]
                os.environ["PYOPENGL_PLATFORM"] = "osmesa"
            return _context(backend, width, height)
        except Exception as exc:  # noqa: BLE001 - any backend failure means: try the next one
            errors.append(f"{backend}: {exc}")
    if by_env:
        errors.append(f"MUJOCO_GL={forced} forces it: unset MUJOCO_GL to let the camera try every backend")
    raise DriverError(
        "the simulator camera cannot create an offscreen GL context ("
        + "; ".join(errors)
        + "). Install Mesa (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6) "
        "or run without the camera."
    )


class TerrainCamera:
    """Renders the robot's downward-forward camera into H x W x 3 uint8 RGB arrays."""

    def __init__(self, m: mujoco.MjModel, camera_name: str, cfg: CameraConfig) -> None:
        self._pid = os.getpid()
        self.width, self.height = cfg.width, cfg.height
        self._ctx, self.backend = _open_context(cfg.backend, cfg.width, cfg.height)
        self._con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scene = mujoco.MjvScene(m, maxgeom=2000)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0
        self._opt.geomgroup[:] = 0
        self._opt.geomgroup[0] = 1  # the world only: the terrain camera must not see the robot's own body
        self._opt.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = m.camera(camera_name).id
        self._rect = mujoco.MjrRect(0, 0, cfg.width, cfg.height)
        self._rgb = np.zeros((cfg.height, cfg.width, 3), np.uint8)
        self._m = m

    def render(self, d: mujoco.MjData) -> np.ndarray:
        """A new frame (a copy; top row first)."""
        if os.getpid() != self._pid:
            raise DriverError("the simulator camera was created before a fork(); create it in this process")
        self._ctx.make_current()
        mujoco.mjv_updateScene(
            self._m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        mujoco.mjr_render(self._rect, self._scene, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        """Free the GL resources (OSMesa complains at exit otherwise). Idempotent."""
        if self._ctx is None:
            return
        if os.getpid() == self._pid:
            self._con.free()
            self._ctx.free()
        self._ctx = None
