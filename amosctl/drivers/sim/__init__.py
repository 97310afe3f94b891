"""The simulated AMOS II on MuJoCo: body, worlds, sensors, camera and the :class:`SimDriver`.

``from amosctl.drivers.sim.config import SimConfig`` stays light (no MuJoCo), so a profile can embed the
``[sim]`` section without slowing ``--help``; the other names import MuJoCo on first use. When
``MUJOCO_GL`` asks for a GL library that is not installed, MuJoCo is imported here with its GL import off
(:mod:`amosctl.drivers.sim.gl`): a run without the camera must not die of the camera's library.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from amosctl.drivers.sim.config import SimConfig
from amosctl.drivers.sim.gl import import_mujoco_safely

import_mujoco_safely()

_LAZY = {
    "SimDriver": "amosctl.drivers.sim.driver",
    "build_model": "amosctl.drivers.sim.driver",
    "TripodPattern": "amosctl.drivers.sim.tripod",
    "TERRAIN_CLASSES": "amosctl.robot",
    "World": "amosctl.drivers.sim.world",
    "list_worlds": "amosctl.drivers.sim.world",
    "load_world": "amosctl.drivers.sim.world",
}

__all__ = ["SimConfig", *_LAZY]


def __getattr__(name: str) -> Any:
    """Import the module of a lazy name. An AttributeError raised while importing it is re-raised as an
    ImportError naming it: Python turns an AttributeError from here into "cannot import name", which
    would hide the real cause."""
    if name in _LAZY:
        try:
            module = import_module(_LAZY[name])
        except AttributeError as exc:
            raise ImportError(f"importing {_LAZY[name]} (for {name}) failed: {exc!r}") from exc
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
