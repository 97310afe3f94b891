"""Sensor plausibility over time: which channels have sent the very same raw byte for too long.

A broken or unplugged sensor usually shows as a frozen byte. Freezing is flagged, not hidden: the value
is kept (a robot standing still may legitimately read the same contact for a while), and the driver
exposes the flag so that the run's log records it.
"""

from __future__ import annotations

import numpy as np

from amosctl.drivers.mboard.channels import SENSOR_CHANNELS
from amosctl.drivers.mboard.wiring import MBoardConfig


class StuckMonitor:
    """Counts, per watched channel, how many reads in a row delivered the same raw byte."""

    def __init__(self, config: MBoardConfig) -> None:
        watched: list[tuple[str, int, int]] = []
        for channel in SENSOR_CHANNELS:
            spec = channel.spec(config.sensors)
            steps = getattr(spec, "stuck_steps", 0)  # inclinometer axes have no stuck_steps
            if spec.channel is not None and steps > 0:
                watched.append((channel.name, spec.channel, steps))
        self._names = [n for n, _, _ in watched]
        self._index = np.array([ch - 1 for _, ch, _ in watched], dtype=int)
        self._limit = np.array([k for _, _, k in watched], dtype=int)
        self._last = np.full(len(watched), -1, dtype=int)
        self._count = np.zeros(len(watched), dtype=int)

    def update(self, raw: np.ndarray) -> tuple[str, ...]:
        """Feed one reply's raw bytes; return the names of the channels that are stuck now."""
        if not self._names:
            return ()
        now = raw[self._index].astype(int)
        same = now == self._last
        self._count = np.where(same, self._count + 1, 1)
        self._last = now
        return tuple(n for n, hit in zip(self._names, self._count >= self._limit, strict=True) if hit)
