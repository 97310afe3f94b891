"""Module III: the phase switching network (12 tanh neurons, feed-forward, Figure A2 / KOH code).

KOH is the original controller closest to the paper (docs/sources.md#koh); its weights:
docs/original-code.md#psn-and-vrn.

H1/H2 turn the control input I2 into two gates; H3..H6 mix the postprocessed CPG signals under those gates;
H7..H10 keep them in the linear range; the outputs PSN10 and PSN11 amplify and centre them. With I2 = 1,
PSN10 follows PCPG1 and PSN11 follows PCPG2; with I2 = 0 the two channels swap. The layers are evaluated
in order within one step, as in the original code.
"""

from __future__ import annotations

import math

from amosctl.runtime.controller.config import PsnConfig


class PhaseSwitchingNetwork:
    """Stateless apart from the last outputs (kept for the snapshot)."""

    __slots__ = ("_c", "psn10", "psn11")

    def __init__(self, config: PsnConfig) -> None:
        self._c = (
            config.control_weight,
            config.control_bias,
            config.cpg_weight,
            config.gate_weight,
            config.hidden_weight,
            config.hidden_bias,
            config.output_weight,
            config.output_bias,
        )
        self.psn10 = 0.0
        self.psn11 = 0.0

    def reset(self) -> None:
        """Clear the stored outputs."""
        self.psn10 = 0.0
        self.psn11 = 0.0

    def step(self, p1: float, p2: float, i2: float) -> tuple[float, float]:
        """Map (PCPG1, PCPG2) and I2 to (PSN10, PSN11)."""
        wc, bc, wp, wg, wh, bh, wo, bo = self._c
        tanh = math.tanh
        g1 = tanh(bc - wc * i2)
        g2 = tanh(wc * i2)
        h3 = tanh(wp * p1 + wg * g1)
        h4 = tanh(wp * p2 + wg * g2)
        h5 = tanh(wp * p2 + wg * g1)
        h6 = tanh(wp * p1 + wg * g2)
        h7 = tanh(wh * h3 + bh)
        h8 = tanh(wh * h4 + bh)
        h9 = tanh(wh * h5 + bh)
        h10 = tanh(wh * h6 + bh)
        self.psn10 = tanh(wo * (h7 + h8) + bo)
        self.psn11 = tanh(wo * (h9 + h10) + bo)
        return self.psn10, self.psn11
