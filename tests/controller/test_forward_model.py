"""Adaptive forward models: learning converges, the result is a hysteresis element, frozen mode replays it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctl_helpers import DelayedContactBody, Run, config

from amosctl.robot import SensorReading
from amosctl.runtime.controller.config import ForwardModelConfig
from amosctl.runtime.controller.controller import Controller
from amosctl.runtime.controller.forward_model import ForwardModels


def record(body: DelayedContactBody, steps: int) -> Run:
    rows = []
    for _ in range(steps):
        body.step()
        rows.append(body.ctl.snapshot_values())
    return Run(body.ctl.snapshot_names(), rows, [])


def test_learning_converges_below_the_stop_threshold(learned_params) -> None:
    params, steps = learned_params
    ctl = Controller(config(cpg={"mi": 0.02}), params)
    body = DelayedContactBody(ctl, delay=2)
    r = record(body, 1500)
    lp = r.legs("lp_error")[1000:]
    assert np.abs(lp).max() < ForwardModelConfig().stop_threshold
    # the prediction is the foot signal: same sign on (nearly) every step
    pred, fc = r.legs("prediction")[1000:], r.legs("fc")[1000:]
    assert np.mean(np.sign(pred) == np.sign(fc)) > 0.97
    # learning moved the weights away from their initial 1.0 and stopped for every leg
    assert max(abs(w - 1.0) for w in params.w_rec + params.w_in + params.bias) > 0.05
    assert steps < 4000


def test_learned_neuron_is_a_hysteresis_element(learned_params) -> None:
    params, _ = learned_params
    sweep = np.concatenate([np.linspace(-1.0, 1.0, 401), np.linspace(1.0, -1.0, 401)])
    for leg in range(6):
        w_rec, w_in, b = params.w_rec[leg], params.w_in[leg], params.bias[leg]
        assert w_rec > 1.0  # a single tanh neuron is bistable only with a self weight above 1
        f, out = 0.0, []
        for x in sweep:  # eq. 5, written out here
            f = math.tanh(w_rec * f + w_in * x + b)
            out.append(f)
        out = np.array(out)
        up = sweep[:401][np.argmax(out[:401] > 0.0)]  # input at which F switches on while rising
        down = sweep[401:][np.argmax(out[401:] < 0.0)]  # ... and off while falling
        assert out[:401].min() < -0.5 and out[:401].max() > 0.5
        assert up - down > 0.1, (leg, up, down)  # a loop, not a single threshold
        # the controller's neuron produces the same loop
        models = ForwardModels(ForwardModelConfig(frozen=True), params)
        mine = [
            models.step(np.full(6, x), np.zeros(6), None) is not None and models.output[leg] for x in sweep
        ]
        assert np.allclose(mine, out, atol=1e-12)


def test_frozen_mode_reproduces_the_learned_predictions(learned_params) -> None:
    params, _ = learned_params
    learner = Controller(config(cpg={"mi": 0.02}))
    frozen = Controller(config(cpg={"mi": 0.02}, forward_model={"frozen": True}), params)
    a = record(DelayedContactBody(learner, delay=2), 3500)
    b = record(DelayedContactBody(frozen, delay=2), 3500)
    assert all(s.converged for s in learner.forward_model_status())
    assert not any(s.learning for s in frozen.forward_model_status())
    # the frozen weights never move and equal the learned ones
    assert np.all(b.legs("fm.w_rec") == np.array(params.w_rec))
    assert np.allclose(a.legs("fm.w_in")[-1], params.w_in) and np.allclose(a.legs("fm.bias")[-1], params.bias)
    # once the learner has stopped, both produce the same expected foot signal
    assert np.allclose(a.legs("prediction")[-1000:], b.legs("prediction")[-1000:], atol=1e-9)


def test_missing_foot_signals_neither_learn_nor_converge() -> None:
    ctl = Controller(config(cpg={"mi": 0.06}))
    for _ in range(3000):
        ctl.step(SensorReading.missing())
    status = ctl.forward_model_status()
    assert not any(s.converged for s in status) and all(s.learning for s in status)
    assert ctl.forward_model_params().w_rec == (1.0,) * 6


@pytest.mark.parametrize("delay", [2, 3])
def test_status_reports_steps_to_convergence(delay: int) -> None:
    ctl = Controller(config(cpg={"mi": 0.02}))
    body = DelayedContactBody(ctl, delay=delay)
    seen = []
    for _ in range(4000):
        body.step()
        seen.extend(ctl.events())
        if all(s.converged for s in ctl.forward_model_status()):
            break
    status = ctl.forward_model_status()
    start = ForwardModelConfig().start_step
    for s in status:
        assert s.converged and not s.learning
        assert ForwardModelConfig().stop_steps < s.steps_to_convergence <= ctl.step_count - start
    assert sorted(leg for kind, leg in seen if kind == "forward_model_converged") == sorted(
        s.leg for s in status
    )
