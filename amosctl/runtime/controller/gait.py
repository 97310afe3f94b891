"""Open-loop gait analysis: run the controller without a body and measure the pattern it generates.

Used by ``amosctl cpg``. Foot contacts are missing (taken as expected), so local leg control stays quiet and
the result is the pure CPG-based pattern. Swing of a leg = its CTr signal above the swing threshold of
local leg control (the same definition the forward models and S use).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from amosctl.robot import DEFAULT_STEP_S, LEG_NAMES, SensorReading
from amosctl.runtime.controller.config import ControllerConfig
from amosctl.runtime.controller.controller import Controller

REFERENCE_LEG = "R3"
"""Phases are relative to the swing onset of the hind right leg (undelayed in the delay lines)."""


class GaitError(ValueError):
    """The run was too short (or the pattern not periodic) to measure the gait."""


@dataclass(frozen=True, slots=True)
class GaitReport:
    """What ``amosctl cpg`` prints; field names are the JSON keys."""

    mi: float
    steps: int
    period_steps: float
    frequency_hz: float
    swing_steps: float
    stance_steps: float
    phase: dict[str, float]
    swing: NDArray[np.bool_]
    """(n, 6) bool swing flags of the analysed window (for the gait diagram)."""


def _period(signal: NDArray[np.float64]) -> float | None:
    """Mean interval between upward zero crossings (linear interpolation), None if fewer than two."""
    s = signal
    idx = np.flatnonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))
    if len(idx) < 2:
        return None
    t = idx + (-s[idx]) / (s[idx + 1] - s[idx])
    return float(np.mean(np.diff(t)))


def _runs(flags: NDArray[np.bool_], value: bool) -> list[int]:
    """Lengths of the complete runs of ``value`` (runs touching either end are dropped)."""
    change = np.flatnonzero(flags[1:] != flags[:-1]) + 1
    bounds = np.concatenate([[0], change, [len(flags)]])
    runs = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if a > 0 and b < len(flags) and bool(flags[a]) == value:
            runs.append(int(b - a))
    return runs


def open_loop_gait(config: ControllerConfig, steps: int, step_s: float = DEFAULT_STEP_S) -> GaitReport:
    """Run ``steps`` open-loop steps and measure period, swing/stance durations and swing-onset phases."""
    controller = Controller(config)
    reading = SensorReading.missing()
    cpg = np.empty(steps)
    ctr = np.empty((steps, len(LEG_NAMES)))
    names = controller.snapshot_names()
    idx, c1 = names.index("ctr.R1"), names.index("cpg.C1")
    for k in range(steps):
        controller.step(reading)
        snap = controller.snapshot_values()
        cpg[k] = snap[c1]
        ctr[k] = snap[idx : idx + len(LEG_NAMES)]
    period = _period(cpg[steps // 4 :])
    if period is None:
        raise GaitError(f"no periodic CPG output within {steps} steps; run more steps")
    tc_d, ctr_d, _ = config.motor.delays()
    # wait for the delay lines to fill and the postprocessing to measure a full period
    start = int(max(ctr_d.max(), tc_d.max())) + 1 + int(math.ceil(1.5 * period))
    if start >= steps - period:
        raise GaitError(
            f"{steps} steps are too few at MI {config.cpg.mi}: need more than {int(start + period) + 1} "
            "(delay lines + 1.5 periods to settle + one to measure)"
        )
    swing = ctr[start:] > config.local_leg.swing_ctr_threshold
    swing_runs = [r for leg in range(len(LEG_NAMES)) for r in _runs(swing[:, leg], True)]
    stance_runs = [r for leg in range(len(LEG_NAMES)) for r in _runs(swing[:, leg], False)]
    if not swing_runs:
        raise GaitError("no leg swings in the analysed window; run more steps")
    onset = [np.flatnonzero(swing[1:, leg] & ~swing[:-1, leg]) + 1 for leg in range(len(LEG_NAMES))]
    ref = onset[LEG_NAMES.index(REFERENCE_LEG)]
    if len(ref) == 0:
        raise GaitError("the reference leg R3 never starts a swing in the analysed window; run more steps")
    phase: dict[str, float] = {}
    for leg, name in enumerate(LEG_NAMES):
        angles = []
        for r in ref:
            later = onset[leg][onset[leg] >= r]
            if len(later):
                angles.append(2.0 * math.pi * (later[0] - r) / period)
        if not angles:
            # this leg's next onset lies beyond the window: measure backwards instead
            earlier = [r - onset[leg][onset[leg] < r][-1] for r in ref if np.any(onset[leg] < r)]
            angles = [-2.0 * math.pi * d / period for d in earlier]
        if not angles:
            raise GaitError(f"leg {name} never starts a swing in the analysed window; run more steps")
        mean = math.atan2(sum(math.sin(a) for a in angles), sum(math.cos(a) for a in angles))
        phase[name] = round((mean / (2.0 * math.pi)) % 1.0, 4) % 1.0
    mean_swing = float(np.mean(swing_runs))
    mean_stance = float(np.mean(stance_runs)) if stance_runs else period - mean_swing
    return GaitReport(
        mi=config.cpg.mi,
        steps=steps,
        period_steps=round(period, 3),
        frequency_hz=round(1.0 / (period * step_s), 4),
        swing_steps=round(mean_swing, 2),
        stance_steps=round(mean_stance, 2),
        phase=phase,
        swing=swing,
    )
