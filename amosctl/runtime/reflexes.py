"""The controller's leg reflexes as the loop reports them: searching (a leg reaching down for ground it
did not find) and elevation (a leg lifting over an obstacle it hit), per leg.

Onsets come from ``controller.events()``; whether a reflex is active now is read from the snapshot's
``searching.<leg>`` / ``elevation.<leg>`` values (see :mod:`amosctl.runtime.controller.snapshot`).
"""

from __future__ import annotations

import numpy as np

from amosctl.robot import LEG_NAMES


class ReflexMonitor:
    """Counts the controller's searching and elevation onsets per leg, and knows which are active now."""

    def __init__(self, names: tuple[str, ...]) -> None:
        index = {n: i for i, n in enumerate(names)}
        self._s = [index.get(f"searching.{leg}") for leg in LEG_NAMES]
        self._e = [index.get(f"elevation.{leg}") for leg in LEG_NAMES]
        self.searching = [False] * len(LEG_NAMES)
        self.elevation = [False] * len(LEG_NAMES)
        self.onsets: dict[str, dict[str, int]] = {
            "searching_onset": dict.fromkeys(LEG_NAMES, 0),
            "elevation_onset": dict.fromkeys(LEG_NAMES, 0),
        }

    def update(self, snapshot: np.ndarray | None, events: tuple[tuple[str, str], ...]) -> None:
        """Count this step's onset events; refresh the active flags when there is a snapshot."""
        for kind, leg in events:
            counts = self.onsets.get(kind)
            if counts is not None and leg in counts:
                counts[leg] += 1
        if snapshot is None:
            return
        self.searching = [i is not None and snapshot[i] > 0.5 for i in self._s]
        self.elevation = [i is not None and snapshot[i] > 0.5 for i in self._e]

    @property
    def searching_events(self) -> dict[str, int]:
        """Searching onsets per leg so far (a copy)."""
        return dict(self.onsets["searching_onset"])

    @property
    def elevation_events(self) -> dict[str, int]:
        """Elevation onsets per leg so far (a copy)."""
        return dict(self.onsets["elevation_onset"])
