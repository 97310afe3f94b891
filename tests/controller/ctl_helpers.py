"""Helpers for the controller tests: config building, recorded runs and a tiny synthetic body.

Importable from the tests because ``conftest.py`` puts this folder on ``sys.path`` (the suite runs with
``--import-mode=importlib``); the name is unique so it cannot clash with other test areas.
"""

from __future__ import annotations

import numpy as np

from amosctl.robot import LEG_NAMES, SensorReading
from amosctl.runtime.controller.config import ControllerConfig
from amosctl.runtime.controller.controller import Controller


def config(**sections: dict) -> ControllerConfig:
    """A validated configuration with the given sections overridden."""
    return ControllerConfig.model_validate(sections)


class Run:
    """Snapshot history of a run, indexable by snapshot name."""

    def __init__(self, names: tuple[str, ...], rows: list[np.ndarray], commands: list[np.ndarray]) -> None:
        self.names = names
        self.data = np.array(rows)
        self.commands = np.array(commands)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]

    def legs(self, group: str) -> np.ndarray:
        """(steps, 6) of a per-leg group, legs in LEG_NAMES order."""
        return np.stack([self[f"{group}.{leg}"] for leg in LEG_NAMES], axis=1)


def run(ctl: Controller, steps: int, reading=None) -> Run:
    """Step ``ctl`` with a fixed reading (default: every sensor missing) and record everything."""
    reading = SensorReading.missing() if reading is None else reading
    rows, cmds = [], []
    for _ in range(steps):
        cmds.append(ctl.step(reading).values.copy())
        rows.append(ctl.snapshot_values())
    return Run(ctl.snapshot_names(), rows, cmds)


class DelayedContactBody:
    """A synthetic body: a foot is on the ground unless its CTr signal was in swing ``delay`` steps ago.

    ``override`` may change the contact of chosen legs and steps (to make a mismatch on purpose).
    """

    def __init__(self, ctl: Controller, delay: int, threshold: float = -0.7) -> None:
        self.ctl = ctl
        self.delay = delay
        self.threshold = threshold
        self.history = [np.full(6, -1.0)] * (delay + 1)
        self.idx = ctl.snapshot_names().index("ctr.R1")

    def expected_contact(self) -> np.ndarray:
        return np.where(self.history[-1 - self.delay] > self.threshold, 0.0, 1.0)

    def step(self, contact: np.ndarray | None = None, **other: np.ndarray) -> np.ndarray:
        """One step; ``other`` sensor arrays (e.g. ``ir=``) go into the reading as given."""
        fc = self.expected_contact() if contact is None else contact
        cmd = self.ctl.step(SensorReading(foot_contact=fc, **other))
        snap = self.ctl.snapshot_values()
        self.history.append(snap[self.idx : self.idx + 6].copy())
        self.history.pop(0)
        return cmd.values
