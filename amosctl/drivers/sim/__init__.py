"""The simulated AMOS II on MuJoCo: body, worlds, sensors, camera and the :class:`SimDriver`.

``from amosctl.drivers.sim.config import SimConfig`` stays light (no MuJoCo), so a profile can embed the
``[sim]`` section without slowing ``--help``; the other names import MuJoCo on first use.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from amosctl.drivers.sim.config import SimConfig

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
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
