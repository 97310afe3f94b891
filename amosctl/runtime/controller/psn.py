"""Module III: the phase switching network (12 tanh neurons, feed-forward, Figure A2 / KOH code).

KOH is the original controller closest to the paper (docs/sources.md#koh); its weights:
docs/original-code.md#psn-and-vrn.

H1/H2 turn the control input I2 into two gates; H3..H6 mix the postprocessed CPG signals under those gates;
H7..H10 keep them in the linear range; the outputs PSN10 and PSN11 amplify and centre them. With I2 = 1,
PSN10 follows PCPG1 and PSN11 follows PCPG2; with I2 = 0 the two channels swap.

Timing (``layer_timing``, docs/original-code.md#layer-timing): with ``"original"`` (the default) every layer
reads the outputs the layer before it held from the previous step, as KOH does; only H3..H6 read this step's
postprocessed CPG. PSN10/11 therefore lag the postprocessed CPG by 2 steps. The first step primes the held
layers as if its inputs had always been applied, so the outputs start without a transient from zeros.
``"same_step"`` evaluates the layers in order within one step (no lag).
"""

from __future__ import annotations

import math

from amosctl.runtime.controller.config import LayerTiming, PsnConfig


class PhaseSwitchingNetwork:
    """The PSN; its state is the outputs held from the previous step (and the last outputs)."""

    __slots__ = ("_c", "_held", "_primed", "_gates", "_h36", "_h710", "psn10", "psn11")

    def __init__(self, config: PsnConfig, timing: LayerTiming = "original") -> None:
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
        self._held = timing == "original"
        self.reset()

    def reset(self) -> None:
        """Clear the held and the stored outputs (the first step primes the held layers)."""
        self._primed = False
        self._gates = (0.0, 0.0)
        self._h36 = (0.0, 0.0, 0.0, 0.0)
        self._h710 = (0.0, 0.0, 0.0, 0.0)
        self.psn10 = 0.0
        self.psn11 = 0.0

    def step(self, p1: float, p2: float, i2: float) -> tuple[float, float]:
        """Map (PCPG1, PCPG2) and I2 to (PSN10, PSN11)."""
        wc, bc, wo, bo = self._c[0], self._c[1], self._c[6], self._c[7]
        tanh = math.tanh
        gates = (tanh(bc - wc * i2), tanh(wc * i2))
        if self._held and not self._primed:
            # start as if the first inputs had always been there: no start-up transient from zero layers
            self._primed = True
            self._gates = gates
            self._h36 = self._mix(p1, p2, gates)
            self._h710 = self._hidden(self._h36)
        g1, g2 = self._gates if self._held else gates
        h36 = self._mix(p1, p2, (g1, g2))
        h710 = self._hidden(self._h36 if self._held else h36)
        h7, h8, h9, h10 = self._h710 if self._held else h710
        self.psn10 = tanh(wo * (h7 + h8) + bo)
        self.psn11 = tanh(wo * (h9 + h10) + bo)
        self._gates, self._h36, self._h710 = gates, h36, h710
        return self.psn10, self.psn11

    def _mix(self, p1: float, p2: float, gates: tuple[float, float]) -> tuple[float, float, float, float]:
        """H3..H6: the postprocessed CPG channels under the I2 gates."""
        wp, wg = self._c[2], self._c[3]
        g1, g2 = gates
        tanh = math.tanh
        return (
            tanh(wp * p1 + wg * g1),
            tanh(wp * p2 + wg * g2),
            tanh(wp * p2 + wg * g1),
            tanh(wp * p1 + wg * g2),
        )

    def _hidden(self, h36: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """H7..H10 from H3..H6."""
        wh, bh = self._c[4], self._c[5]
        tanh = math.tanh
        h3, h4, h5, h6 = h36
        return tanh(wh * h3 + bh), tanh(wh * h4 + bh), tanh(wh * h5 + bh), tanh(wh * h6 + bh)
