"""The run summary's gait/terrain timeline and per-segment mission results (amosctl/runtime/timeline.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

MISSION = """
[[segment]]
name = "quick"
gait = "fast_tripod"
terrain = "hard"
duration_s = 1.5

[[segment]]
name = "careful"
gait = "tetrapod"
terrain = "loose"
duration_s = 1.5
"""


def test_a_two_segment_mission_reports_each_segment_and_the_gait_timeline(tmp_path: Path) -> None:
    from amosctl.app import RunRequest, run
    from amosctl.commands.run import summary_table

    mission = tmp_path / "m.toml"
    mission.write_text(MISSION, encoding="utf-8")
    out = tmp_path / "s.json"
    log = str(tmp_path / "a.mcap")
    request = RunRequest(mission=str(mission), profile="flat", log=log, summary_json=str(out))
    summary = run(request).summary
    data = json.loads(out.read_text(encoding="utf-8"))

    segments = data["segments"]
    assert [s["name"] for s in segments] == ["quick", "careful"]
    assert [s["ended_by"] for s in segments] == ["duration", "duration"]
    assert [s["duration_s"] for s in segments] == pytest.approx([1.5, 1.5], abs=0.05)
    assert all(s["path_m"] > 0.01 and s["distance_m"] > 0.01 and s["energy_j"] > 0 for s in segments)
    # the segments partition the walk; the park after it is reported on its own
    assert sum(s["path_m"] for s in segments) + data["park_path_m"] == pytest.approx(data["path_m"], abs=1e-3)
    walked = sum(s["energy_j"] for s in segments) + data["park_energy_j"]
    assert walked == pytest.approx(data["energy_j"], abs=0.01)
    assert [(s["end"], s["target"], s["reached"]) for s in segments] == [("duration_s", 1.5, True)] * 2

    timeline = data["timeline"]
    assert [(e["gait"], e["mi"], e["terrain"]) for e in timeline] == [
        ("fast_tripod", 0.19, "hard"),
        ("tetrapod", 0.06, "loose"),
    ]
    assert timeline[0]["t"] == 0.0 and timeline[1]["t"] == pytest.approx(1.5, abs=0.05)

    from rich.console import Console

    console = Console(width=200, record=True)
    console.print(summary_table(summary.as_dict()))
    text = console.export_text()
    assert "0.0 s fast_tripod 0.19 hard → 1.5 s tetrapod 0.06 loose" in text
    assert "segment 1 quick" in text and "segment 2 careful" in text


def test_gait_auto_switches_make_the_timeline_and_a_held_gait_adds_nothing() -> None:
    """The timeline is taken from the behaviour's drive events, as the loop hands them over: a ``--gait
    auto`` change of terrain class is one entry; the same class again (or a lost label) is none."""
    from amosctl.profile import load_profile
    from amosctl.runtime.behaviour import BehaviourSelector
    from amosctl.runtime.observer import BodyObserver
    from amosctl.runtime.timeline import RunTimeline

    profile = load_profile("flat").profile
    selector = BehaviourSelector(profile, gait="auto")
    timeline, body = RunTimeline(), BodyObserver(0.1)
    for t, label in ((0.0, "loose"), (0.1, "loose"), (0.2, None), (31.2, "rough"), (31.3, "rough")):
        timeline.update(t, selector.update(t, None, label)[1], body)
    assert timeline.timeline == [
        {"t": 0.0, "gait": "fast_wave", "mi": 0.04, "terrain": "loose"},
        {"t": 31.2, "gait": "tetrapod", "mi": 0.06, "terrain": "rough"},
    ]
    assert timeline.segments(31.4, body, None) == []

    from amosctl.commands.run import timeline_text

    assert timeline_text(timeline.timeline) == "0.0 s fast_wave 0.04 loose → 31.2 s tetrapod 0.06 rough"
