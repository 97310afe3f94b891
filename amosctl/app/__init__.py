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
from amosctl.app.recover import default_recovered_path, recover
from amosctl.app.replay import ReplayReport, ReplayRequest, replay
from amosctl.app.run import RunRequest, RunResult, run

__all__ = [
    "CalibrateRequest",
    "CalibrationReport",
    "ReplayReport",
    "ReplayRequest",
    "RunRequest",
    "RunResult",
    "calibrate",
    "default_recovered_path",
    "recover",
    "replay",
    "run",
]
