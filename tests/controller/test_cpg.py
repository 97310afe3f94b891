"""CPG and postprocessing: period vs MI, phase relation, ramp asymmetry, chaotic variant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctl_helpers import config, run

from amosctl.runtime.controller.controller import Controller
from amosctl.runtime.controller.gait import open_loop_gait


def equations_period(mi: float, steps: int = 6000) -> float:
    """Iterate eqs. 1-4 (W_d0 = 1.4, W_d1 = 0.18, start 0.1/0.1) here and measure the period."""
    o1 = o2 = 0.1
    w = 0.18 + mi
    xs = []
    for _ in range(steps):
        o1, o2 = math.tanh(1.4 * o1 + w * o2), math.tanh(1.4 * o2 - w * o1)
        xs.append(o1)
    x = np.array(xs[steps // 3 :])
    up = [i + x[i] / (x[i] - x[i + 1]) for i in range(len(x) - 1) if x[i] < 0.0 <= x[i + 1]]
    return float((up[-1] - up[0]) / (len(up) - 1))


def controller_period(mi: float, steps: int = 3000) -> float:
    r = run(Controller(config(cpg={"mi": mi})), steps)
    x = r["cpg.C1"][steps // 3 :]
    up = [i + x[i] / (x[i] - x[i + 1]) for i in range(len(x) - 1) if x[i] < 0.0 <= x[i + 1]]
    return float((up[-1] - up[0]) / (len(up) - 1))


@pytest.mark.slow
def test_period_strictly_decreases_with_mi() -> None:
    periods = [controller_period(mi) for mi in np.round(np.arange(0.0, 0.1901, 0.01), 2)]
    assert all(a > b for a, b in zip(periods, periods[1:], strict=False)), periods
    assert periods[0] > 250 and periods[-1] < 31  # about 285 and 29 steps


@pytest.mark.parametrize("mi", [0.02, 0.15])
def test_period_matches_the_equations_within_one_percent(mi: float) -> None:
    expected = equations_period(mi)
    assert controller_period(mi) == pytest.approx(expected, rel=0.01)
    # the command's analysis (zero crossings of the controller's own output) agrees as well
    assert open_loop_gait(config(cpg={"mi": mi}), 1500).period_steps == pytest.approx(expected, rel=0.01)


def test_mi_can_change_at_any_step() -> None:
    ctl = Controller(config(cpg={"mi": 0.02}))
    run(ctl, 300)
    ctl.set_mi(0.18)
    r = run(ctl, 600)
    x = r["cpg.C1"][200:]
    up = [i for i in range(len(x) - 1) if x[i] < 0.0 <= x[i + 1]]
    assert np.mean(np.diff(up)) == pytest.approx(equations_period(0.18), abs=1.0)
    with pytest.raises(ValueError, match="MI"):
        ctl.set_mi(float("nan"))
    with pytest.raises(ValueError, match="MI"):
        ctl.set_mi(2.0)


def test_outputs_differ_in_phase_by_about_a_quarter_period() -> None:
    r = run(Controller(config(cpg={"mi": 0.06})), 2000)
    c1, c2 = r["cpg.C1"][500:], r["cpg.C2"][500:]
    period = equations_period(0.06)
    best = max(range(int(period)), key=lambda k: float(np.dot(c1[: -k or None], c2[k:])))
    lag = best / period * 2 * math.pi
    # C2 follows C1 by pi/2 (rotation matrix with positive W12), within 10 %
    assert lag == pytest.approx(math.pi / 2, rel=0.1) or lag == pytest.approx(3 * math.pi / 2, rel=0.1)


@pytest.mark.parametrize("mi", [0.02, 0.06, 0.18])
def test_postprocessing_ramps_rise_faster_than_they_fall(mi: float) -> None:
    r = run(Controller(config(cpg={"mi": mi})), 1500)
    p = r["pcpg.1"][600:]
    d = np.diff(p)
    rising, falling = np.count_nonzero(d > 0), np.count_nonzero(d < 0)
    assert rising < falling / 3
    assert p.min() >= -1.0 and p.max() <= 1.0
    assert p.max() > 0.9 and p.min() < -0.9  # full triangle wave
    # a triangle wave, not a square one: most samples lie between the extremes
    assert np.mean(np.abs(p) < 0.9) > 0.7


def test_chaotic_mode_iterates_the_footnote_network() -> None:
    ctl = Controller(config(cpg={"mode": "chaotic"}))
    r = run(ctl, 200)
    o1 = o2 = 0.1
    expected = []
    for _ in range(200):
        o1, o2 = math.tanh(-5.5 * o1 + 1.475 * o2 - 5.725), math.tanh(-1.65 * o1 + 0.0 * o2 + 0.25)
        expected.append((o1, o2))
    assert np.allclose(np.stack([r["cpg.C1"], r["cpg.C2"]], axis=1), expected, atol=1e-12)
    assert np.all(np.isfinite(r.commands))
