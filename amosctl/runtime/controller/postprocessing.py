"""Module II: CPG postprocessing - step neurons, up/down counters and ramps (asymmetric triangle waves).

Each CPG output is thresholded into +1 (high) / -1 (low); the steps spent in each state are counted and,
at every switch, stored as the duration of the completed interval. While high, the output ramps up
``2 * count_up / duration_up - 1``; while low it ramps down ``1 - 2 * count_down / duration_down``, each
using the interval measured in the previous period, clipped to [-1, 1]. Before the first complete
interval the duration is unknown and the output sits at +1 (high) or -1 (low), as in the original code.
"""

from __future__ import annotations

from amosctl.runtime.controller.config import PostprocessingConfig


class _Channel:
    __slots__ = ("high", "count", "duration_up", "duration_down", "output")

    def __init__(self) -> None:
        self.high = False
        self.count = 0
        self.duration_up = 0
        self.duration_down = 0
        self.output = -1.0

    def step(self, o: float, threshold: float) -> float:
        high = o >= threshold
        if high != self.high:
            if high:
                self.duration_down = self.count
            else:
                self.duration_up = self.count
            self.count = 0
            self.high = high
        self.count += 1
        if high:
            d = self.duration_up
            y = 2.0 * self.count / d - 1.0 if d > 0 else 1.0
        else:
            d = self.duration_down
            y = 1.0 - 2.0 * self.count / d if d > 0 else -1.0
        if y > 1.0:
            y = 1.0
        elif y < -1.0:
            y = -1.0
        self.output = y
        return y


class CpgPostprocessing:
    """Both postprocessing channels (PCPG 1 and 2)."""

    __slots__ = ("_threshold", "_ch1", "_ch2")

    def __init__(self, config: PostprocessingConfig) -> None:
        self._threshold = config.threshold
        self._ch1 = _Channel()
        self._ch2 = _Channel()

    def reset(self) -> None:
        """Forget counters and durations."""
        self._ch1 = _Channel()
        self._ch2 = _Channel()

    def step(self, o1: float, o2: float) -> tuple[float, float]:
        """Shape the two CPG outputs; returns (PCPG1, PCPG2) in [-1, 1]."""
        th = self._threshold
        return self._ch1.step(o1, th), self._ch2.step(o2, th)

    @property
    def outputs(self) -> tuple[float, float]:
        """The last (PCPG1, PCPG2)."""
        return self._ch1.output, self._ch2.output

    @property
    def durations(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """((up, down) of channel 1, (up, down) of channel 2) in steps, 0 = not measured yet."""
        return (
            (self._ch1.duration_up, self._ch1.duration_down),
            (self._ch2.duration_up, self._ch2.duration_down),
        )
