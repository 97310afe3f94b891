"""Delay lines, the CTr rising-edge rule and the FTi wiring."""

from __future__ import annotations

import numpy as np
import pytest

from amosctl.runtime.controller.config import MotorConfig
from amosctl.runtime.controller.motor_neurons import (
    CTR,
    FTI_MIDDLE,
    FTI_OUTER,
    TC_LEFT,
    TC_RIGHT,
    MotorNeurons,
)

# KOH's wiring (its option_wiring 2, docs/original-code.md#delay-line-wiring), legs R1 R2 R3 L1 L2 L3
TC_DELAY = [32, 16, 0, 80, 64, 48]
CTR_DELAY = [34, 17, 0, 82, 65, 48]
FTI_DELAY = [32, 15, 0, 80, 63, 48]


def impulse_response(
    channel: int, config: MotorConfig, inputs=(1.0, -1.0, -1.0), steps: int = 100
) -> np.ndarray:
    neurons = MotorNeurons(config)
    out = []
    for t in range(steps):
        pre = [0.0] * 5
        if t == 0:
            pre[channel] = 1.0
        out.append(neurons.propagate(pre, inputs).copy())
    return np.array(out)


@pytest.mark.parametrize(
    ("channel", "legs", "delays", "block"),
    [
        (TC_RIGHT, [0, 1, 2], TC_DELAY[:3], 0),
        (TC_LEFT, [3, 4, 5], TC_DELAY[3:], 0),
        (CTR, [0, 1, 2, 3, 4, 5], CTR_DELAY, 6),
        (FTI_OUTER, [0, 2, 3, 5], [FTI_DELAY[i] for i in (0, 2, 3, 5)], 12),
        (FTI_MIDDLE, [1, 4], [FTI_DELAY[i] for i in (1, 4)], 12),
    ],
)
def test_unit_impulse_arrives_exactly_after_each_delay(
    channel: int, legs: list, delays: list, block: int
) -> None:
    r = impulse_response(channel, MotorConfig(ctr_rising_edge_only=False))
    others = [i for i in range(18) if i - block not in legs or not block <= i < block + 6]
    for leg, d in zip(legs, delays, strict=True):
        col = r[:, block + leg]
        assert np.flatnonzero(col).tolist() == [d], (leg, np.flatnonzero(col))
    assert not np.any(r[:, others])


def test_fti_weights_follow_the_insect_like_wiring() -> None:
    r = impulse_response(FTI_OUTER, MotorConfig())
    # forward (I3 = I4 = -1): hind +1.5, front -1.5
    assert r[FTI_DELAY[2], 12 + 2] == pytest.approx(1.5) and r[FTI_DELAY[5], 12 + 5] == pytest.approx(1.5)
    assert r[FTI_DELAY[0], 12 + 0] == pytest.approx(-1.5) and r[FTI_DELAY[3], 12 + 3] == pytest.approx(-1.5)
    m = impulse_response(FTI_MIDDLE, MotorConfig())
    assert m[FTI_DELAY[1], 13] == pytest.approx(-1.2) and m[FTI_DELAY[4], 16] == pytest.approx(-1.2)
    # backward on the right only (I4 = +1): right outer legs flip, left ones do not
    b = impulse_response(FTI_OUTER, MotorConfig(), inputs=(1.0, -1.0, 1.0))
    assert b[FTI_DELAY[2], 14] == pytest.approx(-1.5) and b[FTI_DELAY[5], 17] == pytest.approx(1.5)


def test_i1_zero_silences_every_leg_signal() -> None:
    r = impulse_response(CTR, MotorConfig(ctr_rising_edge_only=False), inputs=(0.0, -1.0, -1.0))
    assert not np.any(r)


def test_ctr_follows_only_the_rising_edge() -> None:
    neurons = MotorNeurons(MotorConfig())
    wave = np.concatenate([np.linspace(-0.9, 0.9, 10), np.linspace(0.9, -0.9, 30)] * 3)
    out = np.array([neurons.propagate([0.0, 0.0, float(v), 0.0, 0.0], (1.0, -1.0, -1.0))[8] for v in wave])
    # R3 (index 2, undelayed): equals the input while it rises, -1 while it falls
    rising = np.diff(wave, prepend=0.0) >= 0  # the line starts at 0
    assert np.allclose(out[rising], wave[rising])
    assert np.all(out[~rising] == -1.0)
