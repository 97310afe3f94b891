"""Module V: six adaptive forward models (paper eqs. 5-9), one per leg, vectorised over the legs.

F(t) = tanh(W_R F(t-1) + W_I C(t) + B) is a single recurrent (hysteresis) neuron fed by the leg's CTr
signal C (the efference copy); P = tanh(p_weight F) sharpens it into the expected foot-contact signal.
Learning is the gradient rule of eqs. 7-9 on the learning error T - F, where T is the preprocessed foot
contact (+1 no contact, -1 contact). The reflex error e = T - P drives local leg control. Learning of a
leg stops for good when its low-pass error |lp| (lp += k (e - lp)) has stayed below the stop threshold for
more than ``stop_steps`` steps (the model has then converged). A leg whose foot signal is missing this step
neither learns nor advances its counter, and its error is 0 (the foot is taken to be as expected).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amosctl.robot import LEG_NAMES, N_LEGS
from amosctl.runtime.controller.config import ForwardModelConfig, ForwardModelParams

W_REC, W_IN, BIAS = 0, 1, 2
"""Rows of the (3, 6) weight matrix."""


class _Constants:
    """Configuration scalars as 6-element arrays: ufuncs on two arrays are ~2x faster than with a float."""

    __slots__ = ("p_weight", "lowpass", "stop_threshold", "stop_steps", "one")

    def __init__(self, c: ForwardModelConfig) -> None:
        self.p_weight = np.full(N_LEGS, c.p_weight)
        self.lowpass = np.full(N_LEGS, c.error_lowpass)
        self.stop_threshold = np.full(N_LEGS, c.stop_threshold)
        self.stop_steps = np.full(N_LEGS, float(c.stop_steps))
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
    """The six forward models; state is a handful of small arrays, updated in place each step."""

    __slots__ = (
        "_c",
        "weights",
        "_act",
        "output",
        "prediction",
        "error",
        "lowpass",
        "_count",
        "_rate",
        "converged",
        "steps_to_convergence",
        "steps",
        "just_converged",
        "_initial",
        "_k",
        "_f_prev",
        "_t1",
        "_g",
        "_below",
        "_done",
        "_jc",
        "_learning",
        "_rows",
        "_active",
    )

    def __init__(self, config: ForwardModelConfig, params: ForwardModelParams | None = None) -> None:
        self._c = config
        if params is None:
            params = ForwardModelParams(
                w_rec=(config.initial_w_rec,) * N_LEGS,
                w_in=(config.initial_w_in,) * N_LEGS,
                bias=(config.initial_bias,) * N_LEGS,
            )
        self._initial = np.array([params.w_rec, params.w_in, params.bias], dtype=float)
        self.weights = self._initial.copy()
        self._rows = (self.weights[W_REC], self.weights[W_IN], self.weights[BIAS])
        self._active = np.zeros(N_LEGS, dtype=bool)
        self._k = _Constants(config)
        self._f_prev = np.zeros(N_LEGS)
        self._t1 = np.zeros(N_LEGS)
        self._g = np.zeros(N_LEGS)
        self._below = np.zeros(N_LEGS, dtype=bool)
        self._done = np.zeros(N_LEGS, dtype=bool)
        self._jc = False
        self._learning = False
        self._act = np.zeros(N_LEGS)
        self.output = np.zeros(N_LEGS)
        self.prediction = np.zeros(N_LEGS)
        self.error = np.zeros(N_LEGS)
        self.lowpass = np.zeros(N_LEGS)
        self._count = np.zeros(N_LEGS)
        self._rate = np.zeros(N_LEGS)
        self.converged = np.zeros(N_LEGS, dtype=bool)
        self.steps_to_convergence = np.full(N_LEGS, -1, dtype=np.int64)
        self.just_converged = np.zeros(N_LEGS, dtype=bool)
        self.steps = 0
        self.reset()

    def reset(self) -> None:
        """Back to the initial (or given) parameters, activities 0, learning on unless frozen."""
        self.weights[:] = self._initial
        for a in (self._act, self.output, self.prediction, self.error, self.lowpass, self._count):
            a[:] = 0.0
        self.converged[:] = False
        self.just_converged[:] = False
        self._jc = False
        self.steps_to_convergence[:] = -1
        self.steps = 0
        self.set_learning(not self._c.frozen)

    @property
    def trained(self) -> np.ndarray:
        """(6,) bool: converged, or frozen with given parameters (errors are meaningful)."""
        return self.converged | (self._c.frozen or self._c.learning_rate == 0.0)

    @property
    def any_just_converged(self) -> bool:
        """Whether some leg converged in the last step."""
        return self._jc

    @property
    def learning(self) -> np.ndarray:
        """(6,) bool: weights still being updated."""
        return self._rate > 0.0

    def set_learning(self, enabled: bool) -> None:
        """Switch learning on (for legs not yet converged) or off for all legs."""
        rate = self._c.learning_rate if enabled else 0.0
        self._rate[:] = np.where(self.converged, 0.0, rate)
        np.greater(self._rate, 0.0, out=self._active)
        self._learning = bool(np.count_nonzero(self._rate))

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
                learning=bool(self._rate[i] > 0.0),
            )
            for i in range(N_LEGS)
        )

    def step(self, ctr: np.ndarray, target: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
        """One step for all legs: predict, compute the reflex error, learn. Returns the error (reused).

        ``ctr``: (6,) CTr signals C(t); ``target``: (6,) preprocessed foot contact T(t); ``valid``: (6,)
        float 1/0 per leg, or None when every foot signal is present. Written as in-place ufuncs on
        preallocated arrays (a 6-element numpy op costs ~0.25 us, so their number is what matters).
        """
        k = self._k
        w_rec, w_in, bias = self._rows
        f_prev, t1, act = self._f_prev, self._t1, self._act
        f = self.output
        np.copyto(f_prev, f)
        np.multiply(w_rec, f_prev, out=act)
        np.multiply(w_in, ctr, out=t1)
        act += t1
        act += bias
        np.tanh(act, out=f)
        p = self.prediction
        np.multiply(f, k.p_weight, out=p)
        np.tanh(p, out=p)
        e = self.error
        np.subtract(target, p, out=e)
        if valid is not None:
            e *= valid
        self.steps += 1
        lp = self.lowpass
        np.subtract(e, lp, out=t1)
        t1 *= k.lowpass
        lp += t1
        if self._jc:
            self.just_converged[:] = False
            self._jc = False
        if not self._learning:
            return e
        # eqs. 7-9: g = mu (T - F)(1 - F^2); W_R += g F(t-1), W_I += g C, B += g
        g = self._g
        np.subtract(target, f, out=g)
        np.multiply(f, f, out=t1)
        np.subtract(k.one, t1, out=t1)
        g *= t1
        g *= self._rate
        if valid is not None:
            g *= valid
        bias += g
        np.multiply(g, f_prev, out=t1)
        w_rec += t1
        np.multiply(g, ctr, out=t1)
        w_in += t1
        # stop criterion: |lp| < threshold for more than stop_steps consecutive (valid) steps
        below = self._below
        np.absolute(lp, out=t1)
        np.less(t1, k.stop_threshold, out=below)
        count = self._count
        count += k.one if valid is None else valid
        count *= below
        done = self._done
        np.greater(count, k.stop_steps, out=done)
        done &= self._active
        if np.count_nonzero(done):
            self.just_converged[:] = done
            self._jc = True
            self.converged |= done
            self.steps_to_convergence[done] = self.steps
            self._rate[done] = 0.0
            self._active[done] = False
            lp[done] = 0.0
            self._learning = bool(np.count_nonzero(self._rate))
        return e
