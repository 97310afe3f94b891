"""Module III: the two velocity regulating networks (left and right), each approximately x * y.

x = tanh(psn_gain * PSN11) is shared; y = tanh(drive_gain * I3) on the left, tanh(drive_gain * I4) on the
right. Four hidden tanh neurons with weights +-A (C = -A) and bias B feed one tanh output with weights +-w.
I = -1 gives forward TC motion on that side, +1 reverses it, 0 removes the TC swing.
"""

from __future__ import annotations

import math

from amosctl.runtime.controller.config import VrnConfig


def vrn_output(x: float, y: float, a: float, b: float, w: float) -> float:
    """The VRN function of its two input-neuron outputs x, y in [-1, 1] (approximately x * y)."""
    tanh = math.tanh
    s = a * (x + y)
    d = a * (x - y)
    return tanh(w * (tanh(s + b) + tanh(-s + b) - tanh(d + b) - tanh(-d + b)))


class VelocityRegulatingNetworks:
    """Both VRNs; stateless apart from the last outputs (kept for the snapshot)."""

    __slots__ = ("_psn_gain", "_drive_gain", "_a", "_b", "_w", "left", "right")

    def __init__(self, config: VrnConfig) -> None:
        self._psn_gain = config.psn_gain
        self._drive_gain = config.drive_gain
        self._a = config.a
        self._b = config.b
        self._w = config.output_weight
        self.left = 0.0
        self.right = 0.0

    def reset(self) -> None:
        """Clear the stored outputs."""
        self.left = 0.0
        self.right = 0.0

    def step(self, psn11: float, i3: float, i4: float) -> tuple[float, float]:
        """Returns (VRN left, VRN right) for PSN11 and the drive inputs I3 (left), I4 (right)."""
        x = math.tanh(self._psn_gain * psn11)
        g = self._drive_gain
        a, b, w = self._a, self._b, self._w
        self.left = vrn_output(x, math.tanh(g * i3), a, b, w)
        self.right = vrn_output(x, math.tanh(g * i4), a, b, w)
        return self.left, self.right
