"""Parking: moving the legs from wherever they are to a safe resting pose in a bounded time.

Stopping a walking robot by cutting torque drops it from standing height, wherever its legs are. The loop
therefore parks first: it eases every joint from the last command it sent (not a measured angle, which a
body may not report) to the profile's park pose, with a smooth-step profile so no joint starts or ends
with a jump in speed. The park takes ``park_time_s`` at most; a second Ctrl-C ends it early.

:func:`limit_command` is the last check before any command reaches a driver: non-finite values are
replaced by the last value sent for that joint, and everything is clipped to the hard joint limits.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from amosctl.profile import ParkPose
from amosctl.robot import BJ, CTR, FTI, N_MOTORS, TC, MotorCommand


def park_pose_values(pose: ParkPose) -> np.ndarray:
    """The park pose as 19 motor values (motor order)."""
    values = np.zeros(N_MOTORS)
    values[TC] = pose.tc
    values[CTR] = pose.ctr
    values[FTI] = pose.fti
    values[BJ] = pose.bj
    return values


def park_steps(park_time_s: float, step_s: float) -> int:
    """Number of control steps a park of ``park_time_s`` takes (at least 1)."""
    return max(1, math.ceil(park_time_s / step_s - 1e-9))


def park_trajectory(start: np.ndarray, target: np.ndarray, steps: int) -> Iterator[MotorCommand]:
    """Commands easing from ``start`` to ``target`` over ``steps`` steps (smooth-step, ends on target)."""
    start = np.clip(np.where(np.isfinite(start), start, target), -1.0, 1.0)
    delta = target - start
    for k in range(1, steps + 1):
        u = k / steps
        s = u * u * (3.0 - 2.0 * u)
        yield MotorCommand(start + s * delta)


def limit_command(
    values: np.ndarray, last: np.ndarray, lower: np.ndarray | float = -1.0, upper: np.ndarray | float = 1.0
) -> np.ndarray:
    """Replace non-finite values by the last sent ones (0 if none) and clip to [lower, upper].

    ``lower``/``upper`` are the controller's hard joint limits (19,) when it reports them; the
    controller already respects them, this is the loop's independent check before the driver.
    """
    if np.isfinite(values).all():
        return np.clip(values, lower, upper)
    fallback = np.where(np.isfinite(last), last, 0.0)
    safe = np.where(np.isfinite(values), values, fallback)
    return np.clip(safe, lower, upper)


class CommandLimiter:
    """The loop's last check before a command reaches the driver, with what that check needs to remember:
    the controller's hard joint limits and the last command sent (the park also starts from it)."""

    def __init__(self, lower: np.ndarray | float, upper: np.ndarray | float, start: np.ndarray) -> None:
        self.lower = np.maximum(lower, -1.0)
        self.upper = np.minimum(upper, 1.0)
        self.last = start
        """The last command sent (before any: ``start``, the park pose)."""
        self.sent = False
        """True once a command was sent (only then is there anything to park from)."""

    def limit(self, values: np.ndarray) -> np.ndarray:
        """:func:`limit_command` against the last command and the joint limits."""
        return limit_command(values, self.last, self.lower, self.upper)

    def record(self, values: np.ndarray) -> None:
        """``values`` went to the driver (or were meant to: a failed write is retried next step)."""
        self.last = values
        self.sent = True
