"""The PSN -> VRN -> premotor timing of the original code (docs/original-code.md#layer-timing).

The reference here is a separate, neuron-by-neuron model written from that description - KOH numbering
(PSN 0..11, VRN 0..13), all activities from the outputs held from the previous step, then tanh on all of
them - and not the controller's own code. Only PSN2..5 read this step's postprocessed CPG, VRN0..3 this
step's PSN11 and drive inputs, and the premotor neurons this step's PSN11 and VRN12/13.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctl_helpers import config, run

from amosctl.runtime.controller.controller import CTR_LAYER_LAG, TC_LAYER_LAG, Controller

STEPS = 400


class KohLayers:
    """PSN, VRN and the TC/CTr premotor neurons of KOH's step, with its held-output update order."""

    def __init__(self) -> None:
        self.psn = [0.0] * 12
        self.vrn = [0.0] * 14

    def step(self, pcpg0: float, pcpg1: float, i2: float, i3: float, i4: float) -> tuple[float, float, float]:
        """Returns the premotor outputs (TR, TL, CR) of this step."""
        o = self.psn  # outputs held from the previous step
        a = [0.0] * 12
        a[0] = -1.0 * i2 + 1.0
        a[1] = 1.0 * i2
        a[2] = 0.5 * pcpg0 - 5.0 * o[0]
        a[3] = 0.5 * pcpg1 - 5.0 * o[1]
        a[4] = 0.5 * pcpg1 - 5.0 * o[0]
        a[5] = 0.5 * pcpg0 - 5.0 * o[1]
        for k in range(6, 10):
            a[k] = 0.5 * o[k - 4] + 0.5
        a[10] = 3.0 * o[6] + 3.0 * o[7] - 1.35
        a[11] = 3.0 * o[8] + 3.0 * o[9] - 1.35
        self.psn = [math.tanh(x) for x in a]
        psn11 = self.psn[11]

        v = self.vrn  # outputs held from the previous step
        big_a, big_b = 1.7246, -2.48285
        b = [0.0] * 14
        b[0], b[1] = 1.75 * psn11, 5.0 * i3  # left inputs x, y
        b[2], b[3] = 1.75 * psn11, 5.0 * i4  # right inputs
        for side, (x, y) in enumerate(((v[0], v[1]), (v[2], v[3]))):
            h = 4 + 4 * side
            b[h] = big_a * x + big_a * y + big_b
            b[h + 1] = -big_a * x - big_a * y + big_b
            b[h + 2] = big_a * x - big_a * y + big_b
            b[h + 3] = -big_a * x + big_a * y + big_b
        b[12] = 0.5 * (v[4] + v[5] - v[6] - v[7])
        b[13] = 0.5 * (v[8] + v[9] - v[10] - v[11])
        self.vrn = [math.tanh(x) for x in b]

        tr = math.tanh(-2.5 * self.vrn[13])
        tl = math.tanh(-2.5 * self.vrn[12])
        cr = math.tanh(5.0 * psn11 - 0.5)
        return tr, tl, cr


@pytest.mark.parametrize("mi", [0.02, 0.19])
def test_tc_and_ctr_match_the_held_layer_model_step_by_step(mi: float) -> None:
    r = run(Controller(config(cpg={"mi": mi})), STEPS)
    model = KohLayers()
    first = (r["pcpg.1"][0], r["pcpg.2"][0], r["input.I2"][0], r["input.I3"][0], r["input.I4"][0])
    for _ in range(8):  # the controller primes its held layers with the first inputs: start settled on them
        model.step(*first)
    expected = np.array(
        [
            model.step(p0, p1, i2, i3, i4)
            for p0, p1, i2, i3, i4 in zip(
                r["pcpg.1"], r["pcpg.2"], r["input.I2"], r["input.I3"], r["input.I4"], strict=True
            )
        ]
    )
    for k, name in enumerate(("premotor.TR", "premotor.TL", "premotor.CR")):
        np.testing.assert_allclose(r[name], expected[:, k], rtol=0, atol=1e-12, err_msg=name)
    # the undelayed hind leg R3: its CTr motor neuron follows the rising edge of CR and is -1 otherwise
    cr = expected[:, 2]
    rising = np.concatenate([[cr[0] >= 0.0], cr[1:] >= cr[:-1]])
    np.testing.assert_allclose(r["ctr.R3"], np.where(rising, cr, -1.0), rtol=0, atol=1e-12)


def _lag(reference: np.ndarray, signal: np.ndarray) -> int:
    """The shift (steps) that best aligns ``signal`` with ``reference`` (0..9)."""
    n = len(reference)
    return max(range(10), key=lambda k: float(np.corrcoef(reference[: n - k], signal[k:])[0, 1]))


@pytest.mark.parametrize("mi", [0.02, 0.06, 0.19])
def test_ctr_lags_the_postprocessed_cpg_by_2_steps_and_tc_by_4(mi: float) -> None:
    r = run(Controller(config(cpg={"mi": mi})), 700)
    pcpg = r["pcpg.2"][300:]
    assert (CTR_LAYER_LAG, TC_LAYER_LAG) == (2, 4)
    assert _lag(pcpg, r["premotor.CR"][300:]) == 2
    # forward walking: TC = tanh(-2.5 VRN) with VRN ~ x y, y = tanh(-5), so TC rises with PCPG2
    assert _lag(pcpg, r["premotor.TR"][300:]) == 4
    assert _lag(pcpg, r["premotor.TL"][300:]) == 4
    # the rise of each cycle (the first step up after a minimum) comes exactly 2 (CTr) and 4 (TC) steps
    # after that of the postprocessed CPG
    rise = _rise_onsets(pcpg)
    assert len(rise) >= 3
    for name, lag in (("premotor.CR", CTR_LAYER_LAG), ("premotor.TR", TC_LAYER_LAG)):
        onsets = _rise_onsets(r[name][300:])
        assert all(np.any(onsets == t + lag) for t in rise[:-1]), (name, rise, onsets)


def _rise_onsets(x: np.ndarray) -> np.ndarray:
    """Steps where a signal starts to rise after falling (a local minimum followed by an increase)."""
    d = np.diff(x)
    return np.flatnonzero((d[:-1] <= 0.0) & (d[1:] > 0.0)) + 2


def test_same_step_timing_has_no_layer_lag() -> None:
    r = run(Controller(config(cpg={"mi": 0.06}, layer_timing="same_step")), 700)
    pcpg = r["pcpg.2"][300:]
    assert _lag(pcpg, r["premotor.CR"][300:]) == 0
    assert _lag(pcpg, r["premotor.TR"][300:]) == 0
