"""Sensor sanitising: one packed vector of the values the controller uses, checked once per step.

Policy (documented for logs): a value outside its documented range is clamped into it and counted as
invalid; a NaN or infinite value is counted as invalid *and* missing and replaced by the channel's last
valid value (initially a neutral default: foot on the ground, nothing seen, dark). Missing foot-contact
legs additionally yield a zero reflex error and no learning (the foot is taken to be as expected); a
missing current leaves N1 unchanged; a missing BJ angle (``angle_missing``: not reported, or invalid) falls
back to the controller's own command. A
wrong-shaped array (a driver bug) counts as all-missing for that sensor. So no sensor value can ever put
NaN/inf into the controller state or its commands.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from amosctl.robot import BJ, SENSOR_ARRAYS, SensorReading

FC = slice(0, 6)
US = slice(6, 8)
IR = slice(8, 14)
LIGHT = slice(14, 17)
CURRENT = 17
BJ_ANGLE = 18
N_VALUES = 19
US_RIGHT, US_LEFT = 6, 7
LIGHT_LEFT, LIGHT_MIDDLE, LIGHT_RIGHT = 14, 15, 16

_GROUPS: tuple[tuple[str, slice, int], ...] = tuple(
    (name, where, len(SENSOR_ARRAYS[name]))
    for name, where in (("foot_contact", FC), ("ultrasonic", US), ("ir", IR), ("light", LIGHT))
)
"""The reading's arrays and where each is packed (the packing is the controller's own layout)."""
assert all(w.stop - w.start == n for _, w, n in _GROUPS), "a packing slice does not fit its sensor array"


class SensorSanitizer:
    """Packs a :class:`SensorReading` into ``values`` (19,), clamped, with missing values replaced."""

    __slots__ = (
        "_lo",
        "_hi",
        "values",
        "_last",
        "_ok",
        "_ok_hi",
        "missing",
        "angle_missing",
        "invalid",
        "n_missing",
        "total_invalid",
    )

    def __init__(self, current_max_a: float) -> None:
        lo = np.zeros(N_VALUES)
        hi = np.ones(N_VALUES)
        hi[CURRENT] = current_max_a
        lo[BJ_ANGLE] = -1.0
        self._lo = lo
        self._hi = hi
        self.values = np.zeros(N_VALUES)
        self._last = np.zeros(N_VALUES)
        self._ok = np.zeros(N_VALUES, dtype=bool)
        self._ok_hi = np.zeros(N_VALUES, dtype=bool)
        self.missing = np.zeros(N_VALUES, dtype=bool)
        self.angle_missing = True
        self.invalid = 0
        self.n_missing = 0
        self.total_invalid = 0
        self.reset()

    def reset(self) -> None:
        """Forget the last valid values and the counters."""
        last = self._last
        last[:] = 0.0
        last[FC] = 1.0  # standing on the ground
        self.values[:] = last
        self.missing[:] = False
        self.invalid = 0
        self.n_missing = 0
        self.total_invalid = 0

    def _pack_slow(self, r: SensorReading) -> None:
        v = self.values
        for name, where, n in _GROUPS:
            a = getattr(r, name, None)
            try:
                arr = np.asarray(a, dtype=float)
            except (TypeError, ValueError):
                arr = None
            v[where] = arr if arr is not None and arr.shape == (n,) else np.nan
        try:
            v[CURRENT] = float(getattr(r, "current_a", np.nan))
        except (TypeError, ValueError):
            v[CURRENT] = np.nan
        self._pack_angle(r)

    def _pack_angle(self, r: SensorReading) -> None:
        angles = getattr(r, "joint_angles", None)
        if angles is None:
            # optional sensor, not reported: expected, not counted; the controller uses its own command
            self.values[BJ_ANGLE] = 0.0
            self.angle_missing = True
            return
        self.angle_missing = False
        try:
            self.values[BJ_ANGLE] = float(angles[BJ])
        except (TypeError, ValueError, IndexError, KeyError):
            self.values[BJ_ANGLE] = np.nan

    def update(self, r: SensorReading) -> NDArray[np.float64]:
        """Sanitise one reading; returns ``values`` (a reused array). Sets the counters and ``missing``."""
        v = self.values
        try:
            np.concatenate((r.foot_contact, r.ultrasonic, r.ir, r.light), out=v[:CURRENT])
            v[CURRENT] = r.current_a
            self._pack_angle(r)
        except (TypeError, ValueError, AttributeError):
            self._pack_slow(r)
        ok = self._ok
        np.greater_equal(v, self._lo, ok)
        np.less_equal(v, self._hi, self._ok_hi)
        np.logical_and(ok, self._ok_hi, ok)
        if np.count_nonzero(ok) == N_VALUES:
            self._last[:] = v
            if self.invalid or self.n_missing:
                self.missing[:] = False
                self.invalid = 0
                self.n_missing = 0
            return v
        finite = np.isfinite(v)
        miss = self.missing
        np.logical_not(finite, miss)
        if miss[BJ_ANGLE]:
            self.angle_missing = True
        self.invalid = int(N_VALUES - np.count_nonzero(ok))
        self.total_invalid += self.invalid
        self.n_missing = int(np.count_nonzero(miss[:BJ_ANGLE]))
        np.copyto(v, self._last, where=miss)
        np.clip(v, self._lo, self._hi, out=v)
        np.copyto(self._last, v)
        return v
