"""``MUJOCO_GL`` naming a GL library that is not installed breaks only the camera, and says which library.

The library is made missing for the child process by hiding it from ``ctypes.util.find_library`` (which
both PyOpenGL and amosctl use to find it), so the test means the same on a machine that has libOSMesa
(CI) as on one that has not.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import FLAT_COLUMNS

WITHOUT_OSMESA = """
import ctypes.util, sys
_real = ctypes.util.find_library
ctypes.util.find_library = lambda name: None if name == "OSMesa" else _real(name)
from amosctl.cli import main
main(sys.argv[1:])
"""


def _amosctl_without_osmesa(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": "osmesa", "COLUMNS": str(FLAT_COLUMNS)}
    env.pop("PYOPENGL_PLATFORM", None)
    return subprocess.run(
        [sys.executable, "-c", WITHOUT_OSMESA, *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip


@pytest.mark.slow
def test_sim_check_runs_without_the_camera_library(tmp_path: Path) -> None:
    done = _amosctl_without_osmesa("sim-check", "--seconds", "0.5", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "cannot import name" not in done.stderr and '"distance_m"' in done.stdout


@pytest.mark.slow
def test_a_run_with_the_camera_names_the_missing_library(tmp_path: Path) -> None:
    done = _amosctl_without_osmesa(
        "run", "--gait", "auto", "--duration", "0.5", "--log", "x.mcap", "--json", cwd=tmp_path
    )
    assert done.returncode == 1, done.stderr
    message = " ".join(done.stderr.split())
    assert "Traceback" not in message
    assert "libOSMesa, which is not installed (apt-get install libosmesa6)" in message
    assert "MUJOCO_GL=osmesa" in message
