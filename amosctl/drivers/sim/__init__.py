"""The simulated AMOS II on MuJoCo: body, worlds, sensors, camera and the :class:`SimDriver`.

Importing this package imports MuJoCo; the CLI imports it inside commands only.
"""

from amosctl.drivers.sim.config import SimConfig
from amosctl.drivers.sim.driver import SimDriver, build_model
from amosctl.drivers.sim.tripod import TripodPattern
from amosctl.drivers.sim.world import TERRAIN_CLASSES, World, list_worlds, load_world

__all__ = [
    "TERRAIN_CLASSES",
    "SimConfig",
    "SimDriver",
    "TripodPattern",
    "World",
    "build_model",
    "list_worlds",
    "load_world",
]
