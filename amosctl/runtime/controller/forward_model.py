"""Module V: six adaptive forward models (paper eqs. 5-9), one per leg, vectorised over the legs.

F(t) = tanh(W_R F(t-1) + W_I C(t) + B) is a single recurrent (hysteresis) neuron fed by the leg's CTr
signal C (the efference copy); P = tanh(p_weight F) sharpens it into the expected foot-contact signal.
Learning is the gradient rule of eqs. 7-9 on the learning error T - F, where T is the preprocessed foot
contact (+1 no contact, -1 contact). The reflex error e = T - P drives local leg control. Learning of a
leg stops for good when its low-pass error |lp| (lp += k (e - lp)) has stayed below the stop threshold for
more than ``stop_steps`` consecutive steps (the model has then converged; lp is reset to 0, as in the
code). A leg whose foot signal is missing this step does not learn, its error is 0 (the foot is taken to
be as expected) and the stop criterion starts counting again: only steps with a real foot signal count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from amosctl.robot import LEG_NAMES, N_LEGS
from amosctl.runtime.controller.config import ForwardModelConfig, ForwardModelParams

W_REC, W_IN, BIAS = 0, 1, 2
"""Rows of the (3, 6) weight matrix W; the input matrix X has the matching rows F(t-1), C(t), 1."""


class _Constants:
    """Configuration scalars as 6-element arrays: ufuncs on two arrays are ~2x faster than with a float."""

    __slots__ = ("p_weight", "lowpass", "stop_threshold", "one")

    def __init__(self, c: ForwardModelConfig) -> None:
        self.p_weight = np.full(N_LEGS, c.p_weight)
        self.lowpass = np.full(N_LEGS, c.error_lowpass)
        self.stop_threshold = np.full(N_LEGS, c.stop_threshold)
        self.one = np.ones(N_LEGS)


@dataclass(frozen=True, slots=True)
class LegModelStatus:
    """Learning state of one leg's forward model."""

    leg: str
    converged: bool
    """The stop criterion has been met (learning stopped)."""
    steps_to_convergence: int | None
    """Forward-model steps (counted from the model's start) until convergence, None if not converged."""
    lowpass_error: float
    """The current low-pass reflex error."""
    learning: bool
    """Weights are still being updated."""


class ForwardModels:
    """The six forward models; state is a handful of small arrays, updated in place each step.

    Per step: a = sum(W * X) with X = [F(t-1), C(t), 1], F = tanh(a), P = tanh(p_weight F), e = T - P;
    while learning, W += g X with g = mu (T - F)(1 - F^2) (eqs. 7-9). Written as in-place ufuncs on
    preallocated arrays: a 6-element numpy operation costs ~0.25 us, so their number is what matters.
    """

    __slots__ = (
        "_c",
        "_k",
        "_initial",
        "_given",
        "weights",
        "_x",
        "_wx",
        "_views",
        "_t1",
        "_g",
        "_bad",
        "_last_bad",
        "_done",
        "_rate",
        "_active",
        "_learning",
        "_jc",
        "output",
        "prediction",
        "error",
        "lowpass",
        "converged",
        "just_converged",
        "steps_to_convergence",
        "steps",
    )

    def __init__(self, config: ForwardModelConfig, params: ForwardModelParams | None = None) -> None:
        self._c = config
        self._k = _Constants(config)
        self._given = params is not None
        if params is None:
            params = ForwardModelParams(
                w_rec=(config.initial_w_rec,) * N_LEGS,
                w_in=(config.initial_w_in,) * N_LEGS,
                bias=(config.initial_bias,) * N_LEGS,
            )
        self._initial = np.array([params.w_rec, params.w_in, params.bias], dtype=float)
        self.weights = self._initial.copy()
        self._x = np.zeros((3, N_LEGS))
        self._wx = np.zeros((3, N_LEGS))
        self._views = (self._x[W_REC], self._x[W_IN], self._wx[W_REC], self._wx[W_IN], self._wx[BIAS])
        self._t1 = np.zeros(N_LEGS)
        self._g = np.zeros(N_LEGS)
        self._bad = np.zeros(N_LEGS, dtype=bool)
        self._last_bad = np.zeros(N_LEGS)
        self._done = np.zeros(N_LEGS, dtype=bool)
        self._rate = np.zeros(N_LEGS)
        self._active = np.zeros(N_LEGS, dtype=bool)
        self._learning = False
        self._jc = False
        self.output = np.zeros(N_LEGS)
        self.prediction = np.zeros(N_LEGS)
        self.error = np.zeros(N_LEGS)
        self.lowpass = np.zeros(N_LEGS)
        self.converged = np.zeros(N_LEGS, dtype=bool)
        self.just_converged = np.zeros(N_LEGS, dtype=bool)
        self.steps_to_convergence = np.full(N_LEGS, -1, dtype=np.int64)
        self.steps = 0
        self.reset()

    def reset(self) -> None:
        """Back to the initial (or given) parameters, activities 0, learning on unless frozen."""
        self.weights[:] = self._initial
        self._x[:] = 0.0
        self._x[BIAS] = 1.0
        for a in (self.output, self.prediction, self.error, self.lowpass, self._last_bad):
            a[:] = 0.0
        self.converged[:] = False
        self.just_converged[:] = False
        self._jc = False
        self.steps_to_convergence[:] = -1
        self.steps = 0
        self.set_learning(not self._c.frozen)

    @property
    def trained(self) -> NDArray[np.bool_]:
        """(6,) bool: errors are meaningful - converged, or started from given (calibrated) parameters."""
        return self.converged | self._given

    @property
    def learning(self) -> NDArray[np.bool_]:
        """(6,) bool: weights still being updated."""
        return self._active.copy()

    @property
    def any_just_converged(self) -> bool:
        """Whether some leg converged in the last step."""
        return self._jc

    def clear_events(self) -> None:
        """Forget last step's convergence onsets (when a step skips the models)."""
        if self._jc:
            self.just_converged[:] = False
            self._jc = False

    def set_learning(self, enabled: bool) -> None:
        """Switch learning on (for legs not yet converged) or off for all legs."""
        rate = self._c.learning_rate if enabled else 0.0
        self._rate[:] = np.where(self.converged, 0.0, rate)
        np.greater(self._rate, 0.0, self._active)
        self._learning = bool(np.count_nonzero(self._active))
        self._last_bad[:] = self.steps  # the stop criterion counts from here

    def params(self) -> ForwardModelParams:
        """The current parameters, as a calibration would store them."""
        w = self.weights
        return ForwardModelParams(
            w_rec=tuple(float(v) for v in w[W_REC]),
            w_in=tuple(float(v) for v in w[W_IN]),
            bias=tuple(float(v) for v in w[BIAS]),
        )

    def status(self) -> tuple[LegModelStatus, ...]:
        """Per leg: converged flag, steps to convergence, low-pass error, learning flag."""
        return tuple(
            LegModelStatus(
                leg=LEG_NAMES[i],
                converged=bool(self.converged[i]),
                steps_to_convergence=int(self.steps_to_convergence[i]) if self.converged[i] else None,
                lowpass_error=float(self.lowpass[i]),
                learning=bool(self._active[i]),
            )
            for i in range(N_LEGS)
        )

    def step(
        self, ctr: NDArray[np.float64], target: NDArray[np.float64], valid: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        """One step for all legs: predict, compute the reflex error, learn. Returns the error (reused).

        ``ctr``: (6,) CTr signals C(t); ``target``: (6,) preprocessed foot contact T(t); ``valid``: (6,)
        float 1/0 per leg, or None when every foot signal is present.
        """
        k = self._k
        wx, t1 = self._wx, self._t1
        x_f, x_c, wx_f, wx_c, wx_b = self._views
        f = self.output
        np.copyto(x_f, f)  # F(t-1)
        np.copyto(x_c, ctr)
        np.multiply(self.weights, self._x, wx)
        np.add(wx_f, wx_c, f)
        np.add(f, wx_b, f)
        np.tanh(f, f)
        p = self.prediction
        np.multiply(f, k.p_weight, p)
        np.tanh(p, p)
        e = self.error
        np.subtract(target, p, e)
        if valid is not None:
            np.multiply(e, valid, e)
        self.steps += 1
        lp = self.lowpass
        np.subtract(e, lp, t1)
        np.multiply(t1, k.lowpass, t1)
        np.add(lp, t1, lp)
        if self._jc:
            self.just_converged[:] = False
            self._jc = False
        if not self._learning:
            return e
        g = self._g
        np.subtract(target, f, g)
        np.multiply(f, f, t1)
        np.subtract(k.one, t1, t1)
        np.multiply(g, t1, g)
        np.multiply(g, self._rate, g)
        if valid is not None:
            np.multiply(g, valid, g)
        np.multiply(self._x, g, wx)
        np.add(self.weights, wx, self.weights)
        # stop criterion: |lp| < threshold (with the foot signal present) for more than stop_steps steps
        bad = self._bad
        np.absolute(lp, t1)
        np.greater_equal(t1, k.stop_threshold, bad)
        if valid is not None:
            bad |= valid == 0.0
        np.copyto(self._last_bad, float(self.steps), where=bad)
        done = self._done
        np.less(self._last_bad, float(self.steps - self._c.stop_steps), done)
        np.logical_and(done, self._active, done)
        if np.count_nonzero(done):
            self.just_converged[:] = done
            self._jc = True
            self.converged |= done
            self.steps_to_convergence[done] = self.steps
            self._rate[done] = 0.0
            self._active[done] = False
            lp[done] = 0.0
            self._learning = bool(np.count_nonzero(self._active))
        return e
