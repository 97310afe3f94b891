"""Reactive backbone-joint control for climbing (Goldschmidt et al. 2012 as coded in GOLD, rho fixed).

Sources: docs/sources.md#gold; the original network: docs/original-code.md#backbone-joint-control.

Six neurons, all scalars:

* n0 (lean up): the mean ultrasonic value, split at the reflex threshold into a predictive channel (below),
  low-passed, weighted by rho, low-passed again ("prolong"), delayed by ``delay_steps`` and amplified,
  clipped to [0, 1]. Seeing an obstacle makes the front segment lean up some time later, for a while.
* n1 (bend down): fires when the mean preprocessed contact of the two front feet says "in the air"
  (> contact_threshold), unless n0 is active; it drives n4 down, so the front bends toward the ground.
* n2/n3 (return): fire when the low-passed joint angle is below -deadband / above +deadband and neither
  n0 nor n1 is active; they drive n4 back toward 0.
* n4: leaky integrator of n1..n3 (time-out behaviour after a lean-up); BJ = clip(n0 + n4, -1, 1).

The ICO learning of rho in the original is not implemented; rho is a fixed parameter.
"""

from __future__ import annotations

from amosctl.runtime.controller.config import BackboneConfig


class BackboneControl:
    """State: two low-passes, the delay ring, the angle low-pass and the integrator n4."""

    __slots__ = (
        "enabled",
        "_c",
        "_ring",
        "_head",
        "_cs_lp",
        "_prolong",
        "_angle_lp",
        "n0",
        "n1",
        "n4",
        "output",
    )

    def __init__(self, config: BackboneConfig) -> None:
        self.enabled = config.enabled
        self._c = config
        self._ring = [0.0] * (config.delay_steps + 1)
        self.reset()

    def reset(self) -> None:
        """Clear all neurons and the delay line."""
        for i in range(len(self._ring)):
            self._ring[i] = 0.0
        self._head = 0
        self._cs_lp = 0.0
        self._prolong = 0.0
        self._angle_lp = 0.0
        self.n0 = 0.0
        self.n1 = 0.0
        self.n4 = 0.0
        self.output = 0.0

    def step(
        self, us_right: float, us_left: float, fc_front_right: float, fc_front_left: float, angle: float
    ) -> float:
        """One step; ``fc_*`` are preprocessed contacts (+1 air), ``angle`` the BJ angle in motor units."""
        c = self._c
        us = 0.5 * (us_right + us_left)
        cs = us if us < c.us_reflex_threshold else 0.0
        self._cs_lp += c.lowpass * (cs - self._cs_lp)
        self._prolong += c.prolong * (c.rho * self._cs_lp - self._prolong)
        ring = self._ring
        n = len(ring)
        ring[self._head] = self._prolong
        self._head = (self._head + 1) % n
        delayed = ring[self._head]  # the oldest sample: delay_steps steps ago
        n0 = c.output_gain * delayed
        n0 = 0.0 if n0 < 0.0 else (1.0 if n0 > 1.0 else n0)
        inhibit = 10.0 * n0
        n1 = 1.0 if 0.5 * (fc_front_right + fc_front_left) - inhibit > c.contact_threshold else 0.0
        self._angle_lp += c.angle_lowpass * (angle - self._angle_lp)
        a = self._angle_lp
        inhibit += 10.0 * n1
        n2 = 1.0 if -a - inhibit > c.angle_deadband else 0.0
        n3 = 1.0 if a - inhibit > c.angle_deadband else 0.0
        r = c.integrator_rate
        self.n4 = c.integrator_leak * self.n4 + r * (n2 - n1 - n3)
        out = n0 + self.n4
        self.output = -1.0 if out < -1.0 else (1.0 if out > 1.0 else out)
        self.n0 = n0
        self.n1 = n1
        return self.output
