"""PSN and VRN: phase switching by I2, the VRN as a multiplier, sign reversal by I3/I4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctl_helpers import config, run

from amosctl.runtime.controller.config import LayerTiming, PsnConfig, VrnConfig
from amosctl.runtime.controller.controller import Controller
from amosctl.runtime.controller.psn import PhaseSwitchingNetwork
from amosctl.runtime.controller.vrn import VelocityRegulatingNetworks, vrn_output

GRID = np.linspace(-1.0, 1.0, 41)
VRN_MAX_ERROR = 0.31
"""Max |VRN(x, y) - x y| on the grid with the reference weights (0.304: the network saturates at ~0.7)."""


def reference_vrn(x: float, y: float) -> float:
    """Figure A2 VRN written out neuron by neuron (A = 1.7246, B = -2.48285, C = -A, output +-0.5)."""
    a, b, c = 1.7246, -2.48285, -1.7246
    h1 = math.tanh(a * x + a * y + b)
    h2 = math.tanh(c * x + c * y + b)
    h3 = math.tanh(a * x + c * y + b)
    h4 = math.tanh(c * x + a * y + b)
    return math.tanh(0.5 * h1 + 0.5 * h2 - 0.5 * h3 - 0.5 * h4)


def test_vrn_matches_figure_a2_and_approximates_the_product() -> None:
    v = VrnConfig()
    errors = []
    for x in GRID:
        for y in GRID:
            out = vrn_output(x, y, v.a, v.b, v.output_weight)
            assert out == pytest.approx(reference_vrn(x, y), abs=1e-12)
            errors.append(abs(out - x * y))
            if abs(x * y) > 0.05:
                assert math.copysign(1.0, out) == math.copysign(1.0, x * y)
    assert max(errors) < VRN_MAX_ERROR
    # the product shape: odd in each input, zero on the axes
    assert vrn_output(0.0, 0.7, v.a, v.b, v.output_weight) == pytest.approx(0.0, abs=1e-12)
    assert vrn_output(0.5, -0.5, v.a, v.b, v.output_weight) == pytest.approx(
        -vrn_output(0.5, 0.5, v.a, v.b, v.output_weight), abs=1e-12
    )


def _settled(step, *args: float) -> tuple[float, float]:
    """Outputs after holding the inputs for 4 steps: with "original" timing the PSN's gates, its two hidden
    layers and its outputs each take one step to pass a change on."""
    for _ in range(4):
        out = step(*args)
    return out


TIMINGS = ("original", "same_step")


@pytest.mark.parametrize("timing", TIMINGS)
@pytest.mark.parametrize("psn11", [-0.5, -0.2, 0.3, 0.48])
def test_vrn_output_reverses_with_its_drive_input(psn11: float, timing: LayerTiming) -> None:
    vrn = VelocityRegulatingNetworks(VrnConfig(), timing)
    forward_left, forward_right = _settled(vrn.step, psn11, -1.0, -1.0)
    back_left, back_right = _settled(vrn.step, psn11, 1.0, 1.0)
    assert back_left == pytest.approx(-forward_left, abs=1e-9) and abs(forward_left) > 0.05
    left, right = _settled(vrn.step, psn11, 1.0, -1.0)  # turn left: only the left side reverses
    assert left == pytest.approx(back_left) and right == pytest.approx(forward_right)
    assert _settled(vrn.step, psn11, 0.0, 0.0) == pytest.approx((0.0, 0.0), abs=1e-12)
    # settled, both timings give the VRN function itself
    v = VrnConfig()
    x = math.tanh(v.psn_gain * psn11)
    assert left == pytest.approx(vrn_output(x, math.tanh(v.drive_gain), v.a, v.b, v.output_weight), abs=1e-12)


@pytest.mark.parametrize("timing", TIMINGS)
def test_psn_follows_and_swaps_the_cpg_channels_with_i2(timing: LayerTiming) -> None:
    psn = PhaseSwitchingNetwork(PsnConfig(), timing)
    ramp = np.linspace(-1.0, 1.0, 21)
    # I2 = 1: PSN10 follows PCPG1 (monotonic in it) and ignores PCPG2; I2 = 0 swaps the roles
    o10 = [_settled(psn.step, p, 0.3, 1.0)[0] for p in ramp]
    assert np.all(np.diff(o10) > 0)
    assert np.ptp([_settled(psn.step, 0.3, p, 1.0)[0] for p in ramp]) < 0.02
    o10_swapped = [_settled(psn.step, 0.3, p, 0.0)[0] for p in ramp]
    assert np.all(np.diff(o10_swapped) > 0)
    assert np.ptp([_settled(psn.step, p, 0.3, 0.0)[0] for p in ramp]) < 0.02
    # the outputs are centred near zero (bias -1.35 after weight 3)
    outs = [_settled(psn.step, p, -p, 1.0) for p in ramp]
    assert -0.6 < min(min(o) for o in outs) < -0.4 and 0.4 < max(max(o) for o in outs) < 0.6


def test_psn11_tracks_the_second_cpg_channel_in_the_controller() -> None:
    r = run(Controller(config(cpg={"mi": 0.06})), 800)
    a, b = r["pcpg.2"][300:], r["psn.11"][300:]
    assert np.corrcoef(a, b)[0, 1] > 0.95
