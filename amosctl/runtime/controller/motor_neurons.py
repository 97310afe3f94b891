"""Module IV: premotor neurons, delay lines, the CTr rising-edge rule and the insect-like FTi wiring.

Five premotor tanh neurons feed one ring buffer: TC right (-2.5 VRN right), TC left (-2.5 VRN left), CTr
(5 PSN11 - 0.5), outer FTi for front and hind legs (-5 PSN11 - 0.5) and middle FTi (5 PSN10 - 0.5). Each
of the 18 leg motor neurons reads its channel after a fixed delay (see :meth:`MotorConfig.delays`; the hind
right leg R3 is undelayed, each leg further forward lags tau, the left side lags tau_L more, CTr lines one
extra step per segment, the middle FTi one step less). The buffer starts with zeros, so delayed signals are
0 until their line has filled, as in the original code.

CTr follows only the rising edge of its delayed signal and is -1 otherwise. FTi: hind +w * (-I), front
-w * (-I) (I = I4 on the right, I3 on the left), middle -w_m. Every output is multiplied by I1 (KOH: 1 =
run, 0 = silence). The outputs stay at premotor level; :mod:`motor_mapping` turns them into joint values.

KOH is the original version closest to the paper (docs/sources.md#koh); the wiring:
docs/original-code.md#delay-line-wiring.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from amosctl.robot import CTR as CTR_MOTORS
from amosctl.robot import FTI as FTI_MOTORS
from amosctl.robot import LEG_POSITION, N_LEGS
from amosctl.robot import TC as TC_MOTORS
from amosctl.runtime.controller.config import MotorConfig

TC_RIGHT, TC_LEFT, CTR, FTI_OUTER, FTI_MIDDLE = range(5)
"""Premotor channel indices in the ring buffer."""
N_CHANNELS = 5


class MotorNeurons:
    """Premotor neurons + delay lines; :meth:`step` returns the 18 leg signals (TC, CTr, FTi x 6 legs)."""

    __slots__ = (
        "_c",
        "_length",
        "_buffer",
        "_table",
        "_head",
        "_gain",
        "_fti_terms",
        "_ctr_prev",
        "_inputs",
        "output",
        "_line",
        "premotor",
    )
    premotor: list[float]
    """This step's five premotor outputs, channel order TC_RIGHT .. FTI_MIDDLE (before the CTr rule)."""

    def __init__(self, config: MotorConfig) -> None:
        self._c = config
        tc_d, ctr_d, fti_d = config.delays()
        self._length = int(max(tc_d.max(), ctr_d.max(), fti_d.max())) + 1
        delays = np.concatenate([tc_d, ctr_d, fti_d])
        channels = np.array(
            [TC_RIGHT] * 3
            + [TC_LEFT] * 3
            + [CTR] * 6
            + [FTI_MIDDLE if LEG_POSITION[leg] == "middle" else FTI_OUTER for leg in range(N_LEGS)]
        )
        heads = np.arange(self._length)[:, None]
        # table[h, k]: flat buffer index of motor neuron k's delayed sample when the newest sample is at h
        self._table = ((heads - delays[None, :]) % self._length) * N_CHANNELS + channels[None, :]
        self._buffer = np.zeros(self._length * N_CHANNELS)
        self._head = -1
        by_position = {
            "front": -config.fti_outer_weight,
            "middle": -config.fti_middle_weight,
            "hind": config.fti_outer_weight,
        }
        # (weight, scales with -I3/-I4) per leg: outer (front, hind) FTi legs reverse with their side
        self._fti_terms = tuple(
            (by_position[LEG_POSITION[leg]], LEG_POSITION[leg] != "middle") for leg in range(N_LEGS)
        )
        self._gain = np.ones(3 * N_LEGS)
        self._inputs = (math.nan, math.nan, math.nan)
        self._ctr_prev = 0.0
        self.output = np.zeros(3 * N_LEGS)
        self._line = [0.0] * N_CHANNELS
        self.premotor = [0.0] * N_CHANNELS

    @property
    def line_length(self) -> int:
        """Steps until every delay line has been filled once (longest delay + 1)."""
        return self._length

    def reset(self) -> None:
        """Empty the delay lines."""
        self._buffer[:] = 0.0
        self._head = -1
        self._ctr_prev = 0.0
        self.output[:] = 0.0
        self.premotor = [0.0] * N_CHANNELS

    def _update_gain(self, i1: float, i3: float, i4: float) -> None:
        """Gains of the 18 outputs: I1 everywhere, times the FTi weights (and -I3/-I4 for outer legs)."""
        self._inputs = (i1, i3, i4)
        g = self._gain
        g[TC_MOTORS.start : CTR_MOTORS.stop] = i1
        side = (-i4, -i4, -i4, -i3, -i3, -i3)
        g[FTI_MOTORS] = [
            i1 * w * (side[leg] if outer else 1.0) for leg, (w, outer) in enumerate(self._fti_terms)
        ]

    def step(
        self,
        vrn_left: float,
        vrn_right: float,
        psn10: float,
        psn11: float,
        inputs: tuple[float, float, float],
    ) -> NDArray[np.float64]:
        """Push this step's premotor signals, return the 18 delayed leg signals (a reused array).

        ``inputs`` is (I1, I3, I4). Order of the result: TC R1..L3, CTr R1..L3, FTi R1..L3.
        """
        c = self._c
        tanh = math.tanh
        pre = self.premotor
        pre[TC_RIGHT] = tanh(c.tc_gain * vrn_right)
        pre[TC_LEFT] = tanh(c.tc_gain * vrn_left)
        ctr = tanh(c.ctr_gain * psn11 + c.ctr_bias)
        pre[CTR] = ctr
        if c.fti_driven:
            pre[FTI_OUTER] = tanh(c.fti_gain * psn11 + c.fti_bias)
            pre[FTI_MIDDLE] = tanh(c.fti_middle_gain * psn10 + c.fti_middle_bias)
        line = self._line
        line[:] = pre
        if c.ctr_rising_edge_only and ctr < self._ctr_prev:
            line[CTR] = -1.0
        self._ctr_prev = ctr
        return self._propagate(line, inputs)

    def propagate(self, premotor: list[float], inputs: tuple[float, float, float]) -> NDArray[np.float64]:
        """Push five premotor values (channel order TC_RIGHT..FTI_MIDDLE) through the delay lines.

        Returns the 18 delayed leg signals (a reused array) after the CTr rising-edge rule, the FTi wiring
        and I1. (For tests and tools; :meth:`step` does the same for its own premotor neurons.)
        """
        line = list(premotor)
        if self._c.ctr_rising_edge_only:
            ctr = line[CTR]
            if ctr < self._ctr_prev:
                line[CTR] = -1.0
            self._ctr_prev = ctr
        return self._propagate(line, inputs)

    def _propagate(self, line: list[float], inputs: tuple[float, float, float]) -> NDArray[np.float64]:
        """Write one sample into the ring buffer and read all 18 delayed motor neurons.

        The CTr rule is applied when a sample is written: a delayed CTr signal is falling exactly when the
        sample it shows was falling when written, so storing -1 for falling samples is equivalent to
        comparing each delayed signal with its own previous value, and costs one comparison per step.
        """
        if inputs != self._inputs:
            self._update_gain(*inputs)
        head = self._head + 1
        if head == self._length:
            head = 0
        self._head = head
        start = head * N_CHANNELS
        self._buffer[start : start + N_CHANNELS] = line
        out = self.output
        self._buffer.take(self._table[head], out=out)
        np.multiply(out, self._gain, out)
        if not self._c.fti_driven:
            out[FTI_MOTORS] = -1.0
        return out
