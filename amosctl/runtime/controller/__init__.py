"""The adaptive neural locomotion controller of Manoonpong et al. (2013), one module per circuit.

``cpg`` (module I) -> ``postprocessing`` (II) -> ``psn`` / ``vrn`` (III) -> ``motor_neurons`` (IV, delay
lines) -> ``motor_mapping``; ``forward_model`` (V) and ``local_leg`` (VI) close the loop per leg;
``preprocessing`` (foot contact, IR, turning MRC, N1), ``backbone`` (climbing) and ``sensors`` (sanitising)
feed it. ``controller.Controller`` composes them; ``config.ControllerConfig`` holds every parameter;
``snapshot`` names the loggable signals; ``gait`` measures open-loop patterns.
"""

from amosctl.runtime.controller.config import DIRECTIONS, ControllerConfig, ForwardModelParams
from amosctl.runtime.controller.controller import SWITCHES, Controller
from amosctl.runtime.controller.forward_model import LegModelStatus

__all__ = ["DIRECTIONS", "SWITCHES", "Controller", "ControllerConfig", "ForwardModelParams", "LegModelStatus"]
