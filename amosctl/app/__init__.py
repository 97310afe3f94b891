"""The Python API of amosctl: the use cases a script, a notebook or a sweep calls directly.

Each function takes a small request (plain data, every option the command line has) and returns a typed
result whose ``as_dict()`` is what the matching command prints with ``--json``. Nothing here prints,
prompts or reads the command line; the CLI (:mod:`amosctl.cli`) only parses, calls these, and renders.

>>> from amosctl.app import RunRequest, run
>>> result = run(RunRequest(profile="rough", duration_s=5))   # doctest: +SKIP
>>> result.summary.as_dict()["forward_m"]                      # doctest: +SKIP

Bad configuration raises :class:`~amosctl.errors.ConfigError` (exit code 2 on the command line) before
the body moves; a run that fails once it moves reports that in its result, after parking the robot.
"""

from __future__ import annotations

from amosctl.app.calibrate import CalibrateRequest, CalibrationReport, calibrate
from amosctl.app.callbacks import ProgressFn, WarningFn
from amosctl.app.cpg import OpenLoopCpg, open_loop_cpg
from amosctl.app.export_model import ExportRequest, ExportResult, export_model
from amosctl.app.gait import GaitResult, analyse_gait
from amosctl.app.mboard import (
    BoardCheck,
    BoardCheckRequest,
    VirtualBoardRequest,
    VirtualBoardSummary,
    check_board,
    serve_virtual_board,
)
from amosctl.app.plot import PlotRequest, PlotResult, plot
from amosctl.app.recover import default_recovered_path, recover
from amosctl.app.replay import ReplayReport, ReplayRequest, replay
from amosctl.app.run import RunRequest, RunResult, run
from amosctl.app.sim_check import SimCheckResult, sim_check
from amosctl.app.terrain import (
    CaptureRequest,
    CaptureResult,
    Classification,
    ImageClass,
    TrainRequest,
    TrainResult,
    capture,
    classify,
    train,
)

# Every module here imports its heavy libraries (MuJoCo, OpenCV, scikit-learn, pyserial) inside the
# functions that need them, so importing the API stays cheap; tests/test_architecture.py checks it.
__all__ = [
    "BoardCheck",
    "BoardCheckRequest",
    "CalibrateRequest",
    "CalibrationReport",
    "CaptureRequest",
    "CaptureResult",
    "ExportRequest",
    "ExportResult",
    "Classification",
    "GaitResult",
    "ImageClass",
    "OpenLoopCpg",
    "PlotRequest",
    "PlotResult",
    "ProgressFn",
    "ReplayReport",
    "ReplayRequest",
    "RunRequest",
    "RunResult",
    "SimCheckResult",
    "TrainRequest",
    "TrainResult",
    "VirtualBoardRequest",
    "VirtualBoardSummary",
    "WarningFn",
    "analyse_gait",
    "calibrate",
    "capture",
    "check_board",
    "classify",
    "default_recovered_path",
    "export_model",
    "open_loop_cpg",
    "plot",
    "recover",
    "replay",
    "run",
    "serve_virtual_board",
    "sim_check",
    "train",
]
