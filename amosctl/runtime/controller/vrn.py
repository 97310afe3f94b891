"""Module III: the two velocity regulating networks (left and right), each approximately x * y.

x = tanh(psn_gain * PSN11) is shared; y = tanh(drive_gain * I3) on the left, tanh(drive_gain * I4) on the
right. Four hidden tanh neurons with weights +-A (C = -A) and bias B feed one tanh output with weights +-w.
I = -1 gives forward TC motion on that side, +1 reverses it, 0 removes the TC swing.

Timing (``layer_timing``, docs/original-code.md#layer-timing): with ``"original"`` (the default) the hidden
layer reads the input neurons' outputs of the previous step and the output neuron the hidden layer's, as
KOH does, so the VRN output lags PSN11 by 2 steps; the first step primes the held layers with its inputs.
``"same_step"`` evaluates the three layers within one step.
"""

from __future__ import annotations

import math

from amosctl.runtime.controller.config import LayerTiming, VrnConfig


def vrn_hidden(x: float, y: float, a: float, b: float) -> tuple[float, float, float, float]:
    """The four hidden neurons (h1..h4) for input-neuron outputs x, y."""
    tanh = math.tanh
    s = a * (x + y)
    d = a * (x - y)
    return tanh(s + b), tanh(-s + b), tanh(d + b), tanh(-d + b)


def vrn_out(h: tuple[float, float, float, float], w: float) -> float:
    """The output neuron for hidden outputs h1..h4."""
    return math.tanh(w * (h[0] + h[1] - h[2] - h[3]))


def vrn_output(x: float, y: float, a: float, b: float, w: float) -> float:
    """The VRN function of its two input-neuron outputs x, y in [-1, 1] (approximately x * y), no lag."""
    return vrn_out(vrn_hidden(x, y, a, b), w)


_ZERO_INPUTS = (0.0, 0.0, 0.0)
_ZERO_HIDDEN = (0.0, 0.0, 0.0, 0.0)


class VelocityRegulatingNetworks:
    """Both VRNs; their state is the outputs held from the previous step (and the last outputs)."""

    __slots__ = (
        "_psn_gain",
        "_drive_gain",
        "_a",
        "_b",
        "_w",
        "_held",
        "_primed",
        "_inputs",
        "_hl",
        "_hr",
        "left",
        "right",
    )

    def __init__(self, config: VrnConfig, timing: LayerTiming = "original") -> None:
        self._psn_gain = config.psn_gain
        self._drive_gain = config.drive_gain
        self._a = config.a
        self._b = config.b
        self._w = config.output_weight
        self._held = timing == "original"
        self.reset()

    def reset(self) -> None:
        """Clear the held and the stored outputs (the first step primes the held layers)."""
        self._primed = False
        self._inputs = _ZERO_INPUTS
        self._hl = self._hr = _ZERO_HIDDEN
        self.left = 0.0
        self.right = 0.0

    def step(self, psn11: float, i3: float, i4: float) -> tuple[float, float]:
        """Returns (VRN left, VRN right) for PSN11 and the drive inputs I3 (left), I4 (right)."""
        tanh = math.tanh
        g = self._drive_gain
        inputs = (tanh(self._psn_gain * psn11), tanh(g * i3), tanh(g * i4))
        a, b, w = self._a, self._b, self._w
        if self._held and not self._primed:
            # start as if the first inputs had always been there (as the PSN does)
            self._primed = True
            self._inputs = inputs
            self._hl = vrn_hidden(inputs[0], inputs[1], a, b)
            self._hr = vrn_hidden(inputs[0], inputs[2], a, b)
        x, y_left, y_right = self._inputs if self._held else inputs
        hl, hr = vrn_hidden(x, y_left, a, b), vrn_hidden(x, y_right, a, b)
        if self._held:
            self.left, self.right = vrn_out(self._hl, w), vrn_out(self._hr, w)
        else:
            self.left, self.right = vrn_out(hl, w), vrn_out(hr, w)
        self._inputs, self._hl, self._hr = inputs, hl, hr
        return self.left, self.right
