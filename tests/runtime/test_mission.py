"""Missions: parsing, bad files, segment progress, and the one place that sets MI and direction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl import paths
from amosctl.errors import ConfigError
from amosctl.profile import load_profile
from amosctl.robot import JointFault, parse_joint
from amosctl.runtime.behaviour import BehaviourSelector
from amosctl.runtime.mission import MissionProgress, load_mission, parse_damage


def _mission(tmp: Path, text: str) -> Path:
    path = tmp / "m.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_every_shipped_mission_parses() -> None:
    names = paths.list_named("missions")
    assert {"gait-switching", "obstacle-avoidance", "climb-step", "leg-damage"} <= set(names)
    for name in names:
        mission, path = load_mission(name)
        assert mission.segment and mission.description
        profile = load_profile(mission.profile or "flat").profile
        BehaviourSelector(profile, mission=MissionProgress(mission, str(path)))  # gaits resolve


def test_segment_fields_parse(tmp_path: Path) -> None:
    text = """
world = "flat"
damage = ["R1.FTi=limp@2.5"]
[[segment]]
gait = 0.07
direction = "left"
distance_m = 0.5
[[segment]]
gait = "auto"
until_s = 20
reflexes = false
backbone = true
[success]
min_forward_m = -1.0
"""
    mission, _ = load_mission(_mission(tmp_path, text))
    a, b = mission.segment
    assert a.gait == 0.07 and a.direction == "left" and a.distance_m == 0.5
    assert b.gait == "auto" and b.until_s == 20 and b.reflexes is False and b.backbone is True
    assert mission.success.min_forward_m == -1.0 and mission.success.not_fallen


@pytest.mark.parametrize(
    ("body", "field", "fragment"),
    [
        ("[[segment]]\nduration_s = 5\ndistance_m = 1\n", "segment.0", "exactly one"),
        ("[[segment]]\n", "segment.0", "exactly one"),
        ("[[segment]]\nduration_s = 5\ngait = 0.9\n", "segment.0.gait", "0..0.5"),
        ('[[segment]]\nduration_s = 5\ndirection = "up"\n', "segment.0.direction", "forward"),
        ("[[segment]]\nduration_s = -1\n", "segment.0.duration_s", "greater than 0"),
        ("[[segment]]\nduration_s = 5\nspeed = 3\n", "segment.0.speed", "unknown key"),
        ('damage = ["R9.TC=limp"]\n[[segment]]\nduration_s = 5\n', "damage", "unknown joint"),
        ('damage = ["R1.TC=broken"]\n[[segment]]\nduration_s = 5\n', "damage", "unknown fault"),
        ("segment = []\n", "segment", "at least 1"),
    ],
)
def test_bad_missions_name_file_and_field(tmp_path: Path, body: str, field: str, fragment: str) -> None:
    path = _mission(tmp_path, body)
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    err = info.value
    assert err.file == str(path)
    assert err.field is not None and err.field.startswith(field)
    assert fragment in str(err)


def test_parse_damage() -> None:
    d = parse_damage("L3.CTr=locked@12.5")
    assert d.motor == parse_joint("CL2") and d.fault is JointFault.LOCKED and d.at_s == 12.5
    assert parse_damage("BJ=limp").at_s == 0.0
    for bad in ("R1.TC", "R1.TC=limp@-1", "R1.TC=limp@soon", "R1.TC=limp@inf"):
        with pytest.raises(ConfigError):
            parse_damage(bad)


def test_progress_by_duration_distance_and_until(tmp_path: Path) -> None:
    text = """
[[segment]]
duration_s = 1.0
[[segment]]
distance_m = 0.5
max_duration_s = 100
[[segment]]
until_s = 30
"""
    mission, _ = load_mission(_mission(tmp_path, text))
    prog = MissionProgress(mission)
    prog.start(0.0, np.zeros(3))
    dt = 0.1
    t, x = 0.0, 0.0
    seen: list[tuple[int, float, float]] = []
    while not prog.finished and t < 100:
        t += dt
        x += 0.01  # 0.1 m/s along x
        if prog.update(t, np.array([x, 0.0, 0.0])):
            seen.append((prog.index, round(t, 6), round(x, 6)))
    # segment 1 ends at 1 s; segment 2 after 0.5 m more (5 s at 0.1 m/s); segment 3 at t = 30 s
    assert seen[0][0] == 1 and seen[0][1] == pytest.approx(1.0)
    assert seen[1][0] == 2 and seen[1][2] == pytest.approx(0.1 + 0.5, abs=0.011)
    assert seen[2][0] == 3 and seen[2][1] == pytest.approx(30.0)
    assert prog.ended_by == ["duration", "distance", "until"] and prog.completed


def test_stuck_distance_segment_gives_up(tmp_path: Path) -> None:
    mission, _ = load_mission(_mission(tmp_path, "[[segment]]\ndistance_m = 1\nmax_duration_s = 2\n"))
    prog = MissionProgress(mission)
    prog.start(0.0, np.zeros(3))
    for k in range(1, 30):
        prog.update(k * 0.1, np.zeros(3))
    assert prog.finished and prog.ended_by == ["max_duration"] and not prog.completed


def test_behaviour_precedence_and_events(tmp_path: Path) -> None:
    profile = load_profile("flat").profile
    text = """
[[segment]]
gait = "tetrapod"
duration_s = 1
[[segment]]
gait = 0.11
direction = "right"
backbone = true
duration_s = 1
[[segment]]
duration_s = 1
"""
    mission, path = load_mission(_mission(tmp_path, text))
    sel = BehaviourSelector(profile, mission=MissionProgress(mission, str(path)))
    drives, kinds = [], []
    for k in range(40):
        drive, events = sel.update(k * 0.1, np.zeros(3))
        drives.append(drive)
        kinds.append([e.kind for e in events])
    assert drives[0].mi == profile.gaits["tetrapod"] and drives[0].direction == "forward"
    assert drives[15].mi == 0.11 and drives[15].direction == "right" and drives[15].backbone
    assert drives[25].mi == 0.11  # unset gait keeps the previous one
    assert drives[25].direction == "forward" and not drives[25].backbone
    assert "gait_switch" in kinds[0] and "gait_switch" in kinds[10] and "gait_switch" not in kinds[20]
    # the command line wins over the mission
    sel = BehaviourSelector(profile, gait="slow_wave", mission=MissionProgress(mission, str(path)))
    assert sel.update(0.0, np.zeros(3))[0].mi == 0.02
    assert sel.update(1.5, np.zeros(3))[0].mi == 0.02


def test_auto_gait_follows_the_terrain_class() -> None:
    profile = load_profile("flat").profile
    sel = BehaviourSelector(profile, gait="auto")
    expect = {t: profile.gaits[profile.terrain_gaits[t]] for t in ("loose", "rough", "hard")}
    assert sel.update(0.0, None, None)[0].mi == expect["hard"]  # no label yet: the hard-ground gait
    drive, events = sel.update(0.1, None, "loose")
    assert drive.mi == expect["loose"] and drive.terrain == "loose" and drive.auto
    assert [e.kind for e in events].count("gait_switch") == 1
    assert sel.update(0.2, None, None)[0].mi == expect["loose"]  # label lost: keep the gait
    assert sel.update(0.3, None, "rough")[0].mi == expect["rough"]
    assert sel.update(0.4, None, "lava")[0].mi == expect["rough"]  # an unmapped class changes nothing


def test_unknown_gait_in_mission_names_the_segment(tmp_path: Path) -> None:
    mission, path = load_mission(_mission(tmp_path, '[[segment]]\ngait = "gallop"\nduration_s = 1\n'))
    with pytest.raises(ConfigError) as info:
        BehaviourSelector(load_profile("flat").profile, mission=MissionProgress(mission, str(path)))
    assert info.value.field == "segment.0.gait" and "tetrapod" in (info.value.allowed or "")


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 18),
    st.sampled_from(["limp", "locked", "LIMP", "Locked"]),
    st.one_of(st.none(), st.floats(0, 1e5, allow_nan=False)),
)
def test_parse_damage_round_trip(motor: int, fault: str, at: float | None) -> None:
    from amosctl.robot import MOTOR_NAMES

    spec = f"{MOTOR_NAMES[motor]}={fault}" + ("" if at is None else f"@{at!r}")
    d = parse_damage(spec)
    assert d.motor == motor and d.fault.value == fault.lower()
    assert d.at_s == (0.0 if at is None else at)


def test_a_mission_names_its_profile_and_the_command_line_wins(tmp_path: Path) -> None:
    from amosctl.app import RunRequest, run

    path = _mission(tmp_path, 'profile = "rough"\n[[segment]]\nduration_s = 0.5\n')
    summary = run(RunRequest(mission=str(path), log=str(tmp_path / "a.mcap"))).summary
    assert summary.profile == "rough" and summary.world == "rough" and summary.gait == "tetrapod"
    summary = run(RunRequest(mission=str(path), profile="flat", log=str(tmp_path / "b.mcap"))).summary
    assert summary.profile == "flat" and summary.world == "flat"


def test_auto_body_lift_follows_the_terrain_class_with_events() -> None:
    """``--gait auto``: the lift comes from [terrain_lift] for the class the gait was chosen for, and each
    change is a ``body_lift`` event and part of the logged drive (so a replay re-applies it)."""
    profile = load_profile("flat").profile
    lift = profile.terrain_lift
    sel = BehaviourSelector(profile, gait="auto")
    drive, events = sel.update(0.0, None, None)
    assert drive.body_lift_deg == lift["hard"]  # no label yet: the floor it stands on
    first = {"from": None, "to": lift["hard"], "terrain": "hard"}
    assert [e.data for e in events if e.kind == "body_lift"] == [first]
    drive, events = sel.update(0.1, None, "loose")
    assert drive.body_lift_deg == lift["loose"]
    assert [e.data for e in events if e.kind == "body_lift"] == [
        {"from": lift["hard"], "to": lift["loose"], "terrain": "loose"}
    ]
    assert next(e.data for e in events if e.kind == "drive")["body_lift_deg"] == lift["loose"]
    drive, events = sel.update(0.2, None, None)  # label lost: keep gait and lift, nothing to log
    assert drive.body_lift_deg == lift["loose"] and not events
    drive, events = sel.update(0.3, None, "vegetated")
    assert drive.body_lift_deg == lift["vegetated"] and "body_lift" in [e.kind for e in events]


def test_a_segment_terrain_and_a_profile_terrain_set_the_lift(tmp_path: Path) -> None:
    text = """
[[segment]]
terrain = "rough"
duration_s = 1
[[segment]]
duration_s = 1
[[segment]]
terrain = "hard"
duration_s = 1
"""
    profile = load_profile("loose").profile  # [walk] terrain = "loose"
    lift = profile.terrain_lift
    assert BehaviourSelector(profile).update(0.0, None)[0].body_lift_deg == lift["loose"]
    mission, path = load_mission(_mission(tmp_path, text))
    sel = BehaviourSelector(profile, mission=MissionProgress(mission, str(path)))
    walking = [np.array([0.05 * k, 0.0, 0.0]) for k in range(40)]  # 0.5 m per second
    lifts = [sel.update(k * 0.1, walking[k])[0].body_lift_deg for k in range(40)]
    # the segment's ground wins over the profile's, and an unset one keeps the last segment's
    assert lifts[0] == lifts[15] == lift["rough"]
    # a lower lift waits until the body walked lift_lower_after_m (0.5 m: 10 steps here) past the switch
    hold = profile.walk.lift_lower_after_m
    assert hold == pytest.approx(0.5)
    assert lifts[20:30] == [lift["rough"]] * 10 and lifts[30] == lift["hard"]
    # standing still (or no position): a body that reports no position lowers at once
    sel = BehaviourSelector(profile, mission=MissionProgress(mission, str(path)))
    lifts = [sel.update(k * 0.1, None)[0].body_lift_deg for k in range(30)]
    assert lifts[21] == lift["hard"]
    # a profile without a ground keeps its controller's configured lift
    flat = load_profile("flat").profile
    assert BehaviourSelector(flat).update(0.0, None)[0].body_lift_deg == flat.controller.mapping.body_lift_deg


def test_a_segment_terrain_must_be_a_class_of_terrain_lift(tmp_path: Path) -> None:
    mission, path = load_mission(_mission(tmp_path, '[[segment]]\nterrain = "lava"\nduration_s = 1\n'))
    with pytest.raises(ConfigError) as info:
        BehaviourSelector(load_profile("flat").profile, mission=MissionProgress(mission, str(path)))
    assert info.value.field == "segment.0.terrain" and "rough" in (info.value.allowed or "")


def test_a_drive_from_an_older_log_leaves_the_lift_alone() -> None:
    """A ``drive`` event written before the lift was an input has no ``body_lift_deg``: the replayed
    controller keeps its configured lift, as the recorded run did."""
    from amosctl.runtime.behaviour import Drive, apply_drive

    old = {"gait": "tetrapod", "mi": 0.06, "direction": "forward", "searching": True, "elevation": True,
           "backbone": False, "obstacle": False}  # fmt: skip
    drive = Drive.from_dict(old)
    assert drive.body_lift_deg is None
    calls: list[str] = []

    class Target:
        def set_mi(self, mi: float) -> None:
            calls.append("mi")

        def set_direction(self, direction: str) -> None:
            calls.append("direction")

        def set_switches(self, **switches: bool) -> None:
            calls.append("switches")

        def set_body_lift(self, deg: float) -> None:
            calls.append("lift")

    apply_drive(Target(), drive)
    assert "lift" not in calls
    apply_drive(Target(), Drive.from_dict({**old, "body_lift_deg": 50.0}))
    assert "lift" in calls
