"""Gait switching on the terrain course (paper section 3, Figure 9): fast wave on loose ground, tetrapod on
rough ground, fast tripod on the floor, with foothold searching adapting the legs on the way and no leg
elevation on the floor. The shipped mission switches the gait and the ground's body lift by distance walked
(each stretch ends 0.1 m before its patch does); the camera-driven variant (gait ``auto``) is tested with the
terrain classifier. Read back from the run's own log.

Departure from Figure 9C: on the yielding loose and rough patches the elevation reflex fires (about two
onsets a second). Lifted 50 deg, the feet carry the whole weight and sink 3.5-5 cm, and a swing lifts a foot
about 6 cm, so a swing starts inside the medium and its drag reads as an early contact (docs/simulator.md,
energy per metre on the yielding grounds). On the floor it stays silent, as in the paper, once the hind feet
have stepped out of the rough soil."""

from __future__ import annotations

from pathlib import Path

import pytest

from amosctl import paths
from amosctl.app import RunRequest, run
from amosctl.drivers.sim import load_world
from amosctl.runtime.log import open_log

pytestmark = pytest.mark.slow


def test_the_course_is_walked_with_the_paper_gait_on_each_patch(tmp_path: Path) -> None:
    log = tmp_path / "course.mcap"
    done = run(RunRequest(mission=str(paths.resolve("missions", "gait-switching")), log=str(log)))
    summary, result = done.summary, done.outcome
    assert result.error is None and not result.fell
    reader = open_log(log)
    mi = [s.snapshot["mi"] for s in reader.steps(snapshot=True)]
    mi = [v for v in mi if v == v]  # the park steps at the end log NaN snapshots
    switches = [e.data["mi_to"] for e in reader.events() if e.kind == "gait_switch"]
    # the paper's order: loose -> fast wave 0.04, rough -> tetrapod 0.06, hard -> fast tripod 0.19
    assert switches == [0.04, 0.06, 0.19]
    assert mi[0] == 0.04 and mi[-1] == 0.19 and sorted(set(mi)) == [0.04, 0.06, 0.19]
    # and it crossed the loose and rough patches onto the floor
    world = load_world("terrain-course")
    hard = next(p for p in world.patches if p.terrain == "hard")
    assert world.start.x + summary.forward_m > hard.x[0]
    # reflexes: searching adapts the legs on the course (paper Figure 9C)
    assert sum(summary.searching_events.values()) > 0
    # elevation stays silent on the floor once the whole body is on it: the last 5 s of the floor stretch.
    # Before that the hind feet, 3.5-5 cm deep in the rough soil, meet the floor's edge in swing and elevate
    # (a real 4 cm step, which the paper's gravel-to-floor transition did not have)
    events = list(reader.events())
    end = summary.duration_s
    lowered = next(e.t for e in events if e.kind == "body_lift" and e.data["terrain"] == "hard")
    assert lowered < end - 5.0
    assert [e.t for e in events if e.kind == "elevation_onset" and e.t > end - 5.0] == []


@pytest.mark.gl
def test_auto_gait_follows_the_camera_loose_rough_hard(tmp_path: Path) -> None:
    """``--gait auto``: the camera's terrain class picks the gait (paper Figure 9). On the simulator the
    classifier runs inline in body time, so the run is deterministic and faster than real time."""
    log = tmp_path / "auto.mcap"
    done = run(RunRequest(world="terrain-course", gait="auto", duration_s=90.0, log=str(log)))
    summary, result = done.summary, done.outcome
    assert result.error is None and not result.fell
    reader = open_log(log)
    events = list(reader.events())
    switches = [(e.data["terrain"], e.data["mi_to"]) for e in events if e.kind == "gait_switch"]
    switches = [s for s in switches if s[0] is not None]  # the first is the profile's start gait
    # the paper's map: loose -> fast wave 0.04, rough -> tetrapod 0.06, hard -> fast tripod 0.19
    assert switches == [("loose", 0.04), ("rough", 0.06), ("hard", 0.19)]
    labels = [e.data for e in events if e.kind == "terrain_label"]
    frames = sum(1 for _ in reader.frames())
    # one label per classified frame at the classifier's 5 Hz (frames come at 9 Hz), with a confidence
    assert 4.0 * summary.duration_s <= len(labels) <= 5.5 * summary.duration_s < frames
    assert all(0.0 <= lab["confidence"] <= 1.0 for lab in labels)
    # it walked across the loose and rough patches (the camera sees the floor ~0.1 m before the trunk)
    world = load_world("terrain-course")
    rough = next(p for p in world.patches if p.terrain == "rough")
    assert world.start.x + summary.forward_m > rough.x[1] - 0.2
    stable = [lab["stable"] for lab in labels]
    assert stable.index("rough") < stable.index("hard") and "loose" in stable[: len(stable) // 4]
