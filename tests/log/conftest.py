"""Shared fixtures for the log tests: deterministic step data with NaN, infinities and awkward floats."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from amosctl.robot import MotorCommand, SensorReading
from amosctl.runtime.log import LogWriter

SNAPSHOT_NAMES = [f"cpg.o{i}" if i < 2 else f"signal_{i}" for i in range(150)]
STEP_S = 0.0372

AWKWARD = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308, 0.1, 1 / 3, -2.5e-310])


def make_step(k: int, seed: int = 7) -> tuple[SensorReading, MotorCommand, np.ndarray]:
    """Step ``k``'s data, a pure function of (k, seed); some steps carry NaN/inf/subnormals/-0.0."""
    rng = np.random.default_rng([seed, k])

    def arr(n: int) -> np.ndarray:
        a = rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n)
        if k % 7 == 3:
            a[rng.integers(0, n)] = AWKWARD[k % len(AWKWARD)]
        return a

    sensors = SensorReading(
        t=k * STEP_S + float(rng.random()) * 1e-3,
        foot_contact=arr(6),
        ultrasonic=arr(2),
        ir=arr(6),
        current_a=float("nan") if k % 11 == 5 else float(rng.random()),
        inclinometer_deg=arr(2),
        light=arr(3),
        joint_angles=arr(19) if k % 2 else None,
    )
    return sensors, MotorCommand(arr(19)), arr(len(SNAPSHOT_NAMES))


def write_log(path: Path, n_steps: int, **kwargs: object) -> Path:
    """A finished log of ``n_steps`` steps of :func:`make_step` data plus a few events."""
    meta = {"profile": "flat", "calibration": "none", "driver": "sim", "world": "flat", "seed": "7"}
    with LogWriter(path, meta, SNAPSHOT_NAMES, **kwargs) as w:
        for k in range(n_steps):
            s, c, snap = make_step(k)
            w.write_step(k, k * STEP_S, s, c, snap)
            if k % 40 == 0:
                w.write_event(k * STEP_S, "gait_switch", {"mi": 0.19, "gait": "fast tripod", "k": k})
    return path


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-for-bit equality of two float64 arrays (NaN payloads aside: any NaN equals any NaN)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return False
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    return bool(
        np.array_equal(nan_a, nan_b) and np.array_equal(a[~nan_a].view(np.int64), b[~nan_b].view(np.int64))
    )


@pytest.fixture(scope="session")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 400-step log (several chunks: flushed once per second of log time)."""
    return write_log(tmp_path_factory.mktemp("log") / "small.mcap", 400)


@pytest.fixture(scope="session")
def logdata() -> SimpleNamespace:
    """The helpers above, for test modules (which cannot import conftest under --import-mode=importlib)."""
    return SimpleNamespace(
        make_step=make_step,
        write_log=write_log,
        same_bits=same_bits,
        names=SNAPSHOT_NAMES,
        step_s=STEP_S,
        conftest_dir=str(Path(__file__).parent),
    )
