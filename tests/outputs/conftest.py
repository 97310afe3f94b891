"""Fixtures of the output-guard tests: small filesystems that fill up or are read-only, and finished logs.

A "full disk" and a "read-only disk" are real: a small tmpfs mounted for the test (as root), filled with a
file until the kernel answers ENOSPC, or remounted read-only (a ``chmod 555`` folder does not stop root).
Where mounting is not allowed the tests that need it are skipped.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from gl_helpers import in_ci

from amosctl.robot import MotorCommand, SensorReading
from amosctl.runtime.log import LogWriter


def _mount(folder: Path, size: str, *, read_only: bool = False) -> bool:
    opts = f"size={size}" + (",ro" if read_only else "")
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(folder)], capture_output=True, check=False
    )
    return proc.returncode == 0


@pytest.fixture
def small_fs(tmp_path: Path) -> Iterator[Callable[..., Path]]:
    """``small_fs(size="64k", full=False, read_only=False)``: a fresh tmpfs folder of that size; ``full``
    fills it (a file ``filler`` until ENOSPC), ``read_only`` mounts it read-only. Unmounted afterwards."""
    mounted: list[Path] = []

    def make(size: str = "64k", *, full: bool = False, read_only: bool = False) -> Path:
        folder = tmp_path / f"fs{len(mounted)}"
        folder.mkdir()
        if os.geteuid() != 0 or not _mount(folder, size, read_only=read_only):
            why = "cannot mount a tmpfs here (needs root): the full/read-only disk case is not checked"
            if in_ci():  # CI runs as root: a failing mount there is a broken check, not a missing one
                pytest.fail(why)
            pytest.skip(why)
        mounted.append(folder)
        if full:
            fill(folder)
        return folder

    yield make
    for folder in reversed(mounted):
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, check=False)


def fill(folder: Path) -> None:
    """Fill the filesystem of ``folder`` with ``folder/filler`` until a write fails with ENOSPC."""
    with open(folder / "filler", "wb", buffering=0) as f:
        block = b"\0" * 4096
        try:
            while True:
                f.write(block)
        except OSError:
            pass
        try:
            while True:
                f.write(b"\0")
        except OSError:
            pass


def write_log(path: Path, steps: int = 5) -> Path:
    """A finished amosctl log of ``steps`` steps (zeros), written by the real writer."""
    with LogWriter(path, {"profile": "test"}, ["x"]) as w:
        for k in range(steps):
            w.write_step(k, k * 0.0372, SensorReading(), MotorCommand.neutral(), np.zeros(1))
    return path


@pytest.fixture
def finished_log() -> Callable[..., Path]:
    """``finished_log(path, steps=5)``: write a finished amosctl log there."""
    return write_log
