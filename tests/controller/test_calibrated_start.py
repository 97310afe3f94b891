"""When the forward models (and so the reflexes) start: with calibrated parameters as soon as every leg's
delayed CTr signal is shaped, not after the 500 steps the learning from scratch waits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctl_helpers import config, run

from amosctl.runtime.controller.config import ForwardModelParams
from amosctl.runtime.controller.controller import CTR_LAYER_LAG, Controller


def _first_full_period(mi: float, threshold: float = 0.85) -> int:
    """Step (1-based) at which both postprocessed CPG channels have completed one high and one low interval,
    from the CPG equations (W11 = W22 = 1.4, W12 = -W21 = 0.18 + MI, outputs from 0.1)."""
    o1 = o2 = 0.1
    done = [set(), set()]
    prev = [False, False]
    for step in range(1, 10_000):
        o1, o2 = math.tanh(1.4 * o1 + (0.18 + mi) * o2), math.tanh(1.4 * o2 - (0.18 + mi) * o1)
        for ch, o in enumerate((o1, o2)):
            high = o >= threshold
            if high != prev[ch] and step > 1:
                done[ch].add("up" if not high else "down")  # an interval of the other state just ended
            prev[ch] = high
        if all(len(d) == 2 for d in done):
            return step
    raise AssertionError("no full period")


def _start_step(ctl: Controller, steps: int) -> int:
    """First step at which the forward models produced a prediction."""
    r = run(ctl, steps)  # every sensor missing: the models still predict (errors are zeroed)
    active = np.flatnonzero(np.any(r.legs("prediction") != 0.0, axis=1))
    return int(r["step"][active[0]])


@pytest.mark.parametrize("mi", [0.02, 0.06, 0.19])
def test_calibrated_models_start_when_the_delay_lines_carry_shaped_signals(mi: float) -> None:
    c = config(cpg={"mi": mi})
    ctl = Controller(c, ForwardModelParams())
    tau, tau_l, extra = c.motor.tau, c.motor.tau_l, c.motor.ctr_extra_lag
    longest = max(2 * (tau + extra), 2 * tau, tau + c.motor.fti_middle_offset) + tau_l  # L1's lines
    # the first shaped sample passes the PSN's held layers, fills the lines once, then the first model step
    expected = _first_full_period(mi) + CTR_LAYER_LAG + longest + 1 + 1
    start = _start_step(ctl, 700)
    assert start == expected
    assert start < c.forward_model.start_step  # well before the 500 steps of learning from scratch


def test_learning_models_and_the_start_step_rule_wait_for_start_step() -> None:
    learning = Controller(config(cpg={"mi": 0.06}))
    assert _start_step(learning, 700) == 501
    fixed = Controller(
        config(cpg={"mi": 0.06}, forward_model={"calibrated_start": "start_step"}), ForwardModelParams()
    )
    assert _start_step(fixed, 700) == 501
