"""The monitor the loop holds: frames in, a smoothed class out, holding on stale input."""

from __future__ import annotations

import pytest

from amosctl.errors import AmosError
from amosctl.robot import CameraFrame
from amosctl.terrain.config import RuntimeConfig, TerrainConfig
from amosctl.terrain.online import TerrainMonitor


def test_monitor_switches_after_agreement_and_holds_when_stale(trained, texture):
    clf, _ = trained
    cfg = TerrainConfig(runtime=RuntimeConfig(rate_hz=5.0, window=3, agreement=2, stale_after_s=1.0))
    seen = []
    with TerrainMonitor(clf, cfg) as monitor:
        frames = [("vegetated", k) for k in range(3)] + [("rough", k) for k in range(3)]
        for k, (cls, seed) in enumerate(frames):
            monitor.submit(CameraFrame(texture(cls, 7000 + seed), 0.25 * k))
            monitor.wait_idle(10.0)
            seen.append(monitor.label())
        assert seen[0] is None  # one vote of two needed
        assert seen[1:3] == ["vegetated", "vegetated"]
        assert seen[3] == "vegetated"  # one rough vote: held
        assert seen[4:] == ["rough", "rough"]
        assert monitor.label(now=0.25 * 5 + 2.0) == "rough"
        status = monitor.status()
        assert status.decision.reason.startswith("stale:")
        assert status.label is not None and status.label.cls == "rough"


def test_monitor_from_config_checks_the_models_classes(tmp_path):
    with TerrainMonitor.from_config(TerrainConfig()) as monitor:  # the shipped model
        assert monitor.label() is None
    with pytest.raises(AmosError, match="expects"):
        TerrainMonitor.from_config(TerrainConfig(classes=["hard", "loose"]))
