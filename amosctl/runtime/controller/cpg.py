"""Module I: the two-neuron CPG with neuromodulation (paper eqs. 1-4) and its chaotic variant.

The math is a pure function of the previous outputs; :class:`Cpg` only holds the two outputs. Both neurons
update synchronously from the previous step's outputs (eq. 1), ``o = tanh(a)``.
"""

from __future__ import annotations

import math

from amosctl.runtime.controller.config import CpgConfig


def so2_step(o1: float, o2: float, w_self: float, w_cross: float) -> tuple[float, float]:
    """One step of the modulated oscillator: W11 = W22 = w_self, W12 = w_cross, W21 = -w_cross."""
    return math.tanh(w_self * o1 + w_cross * o2), math.tanh(w_self * o2 - w_cross * o1)


def chaotic_step(o1: float, o2: float, c: CpgConfig) -> tuple[float, float]:
    """One step of the chaotic two-neuron network of the paper's footnote 3."""
    return (
        math.tanh(c.chaotic_w11 * o1 + c.chaotic_w12 * o2 + c.chaotic_b1),
        math.tanh(c.chaotic_w21 * o1 + c.chaotic_w22 * o2 + c.chaotic_b2),
    )


class Cpg:
    """The CPG state (outputs C1, C2); MI may change at any step (it only enters the cross weights)."""

    __slots__ = ("_config", "_w_self", "_w_d1", "_chaotic", "o1", "o2")

    def __init__(self, config: CpgConfig) -> None:
        self._config = config
        self._w_self = config.w_d0
        self._w_d1 = config.w_d1
        self._chaotic = config.mode == "chaotic"
        self.o1 = config.initial_output
        self.o2 = config.initial_output

    def reset(self) -> None:
        """Back to the initial outputs."""
        self.o1 = self._config.initial_output
        self.o2 = self._config.initial_output

    def step(self, mi: float) -> tuple[float, float]:
        """Advance one step with modulatory input ``mi``; returns (C1, C2)."""
        if self._chaotic:
            self.o1, self.o2 = chaotic_step(self.o1, self.o2, self._config)
        else:
            self.o1, self.o2 = so2_step(self.o1, self.o2, self._w_self, self._w_d1 + mi)
        return self.o1, self.o2
