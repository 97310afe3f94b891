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

from amosctl.analysis.phase import REFERENCE_LEG as REFERENCE_LEG  # re-exported: ``amosctl cpg`` names it
from amosctl.analysis.phase import complete_runs, onset_phases, swing_onsets, zero_crossing_period
from amosctl.robot import DEFAULT_STEP_S, LEG_NAMES, SensorReading
from amosctl.runtime.controller.config import ControllerConfig
from amosctl.runtime.controller.controller import Controller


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


def settle_steps(config: ControllerConfig, period: float) -> int:
    """Steps before the pattern is periodic: the delay lines fill, then the postprocessing measures a
    full period (1.5 periods to settle). The measured gait analysis skips the same start-up."""
    tc_d, ctr_d, _ = config.motor.delays()
    return int(max(ctr_d.max(), tc_d.max())) + 1 + int(math.ceil(1.5 * period))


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
    period = zero_crossing_period(cpg[steps // 4 :])
    if period is None:
        raise GaitError(f"no periodic CPG output within {steps} steps; run more steps")
    start = settle_steps(config, period)
    if start >= steps - period:
        raise GaitError(
            f"{steps} steps are too few at MI {config.cpg.mi}: need more than {int(start + period) + 1} "
            "(delay lines + 1.5 periods to settle + one to measure)"
        )
    swing = ctr[start:] > config.local_leg.swing_ctr_threshold
    swing_runs = [r for leg in range(len(LEG_NAMES)) for r in complete_runs(swing[:, leg], True)]
    stance_runs = [r for leg in range(len(LEG_NAMES)) for r in complete_runs(swing[:, leg], False)]
    if not swing_runs:
        raise GaitError("no leg swings in the analysed window; run more steps")
    onsets = swing_onsets(swing)
    if len(onsets[LEG_NAMES.index(REFERENCE_LEG)]) == 0:
        raise GaitError("the reference leg R3 never starts a swing in the analysed window; run more steps")
    phase: dict[str, float] = {}
    phases = onset_phases(onsets, period, LEG_NAMES.index(REFERENCE_LEG))
    for name, value in zip(LEG_NAMES, phases, strict=True):
        if value is None:
            raise GaitError(f"leg {name} never starts a swing in the analysed window; run more steps")
        phase[name] = value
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
