"""Running the real console script in a subprocess, as a user would."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def run_amosctl(
    *args: str,
    cwd: Path | None = None,
    timeout: float = 300,
    columns: int | None = None,
    flat_stderr: bool = False,
) -> subprocess.CompletedProcess[str]:
    """``python -m amosctl ARGS``; never raises on a non-zero exit.

    ``columns`` sets the terminal width rich wraps to; ``flat_stderr`` undoes rich's line wrapping in
    stderr (runs of white space become one space) so messages can be matched as one line.
    """
    env = {**os.environ, "COLUMNS": str(columns)} if columns else None
    proc = subprocess.run(
        [sys.executable, "-m", "amosctl", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env=env,
    )
    if flat_stderr:
        proc.stderr = " ".join(proc.stderr.split())
    return proc
