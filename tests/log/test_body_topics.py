"""A simulator run's log carries the body in Foxglove's own schemas, and format 1 logs still read.

Decoded with the stock ``mcap`` library, independently of amosctl's reader; the field names and types are
those of Foxglove's documented ``FrameTransforms``, ``PoseInFrame`` and ``SceneUpdate`` schemas
(docs/logging.md#the-body-in-the-log).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from amosctl.app import RunRequest, run
from amosctl.robot import MOTOR_NAMES
from amosctl.runtime.log import open_log
from amosctl.runtime.log.schemas import SCENE_PRIMITIVES, TF_EVERY_STEPS

V1_LOG = Path(__file__).parent / "data" / "v1-log.mcap"
"""Written by the format 1 writer before format 2 existed: 12 steps of conftest.make_step data (snapshot
names [:8]), one 8x8 PNG frame at step 5, gait_switch events at steps 0, 5, 10."""


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("body") / "walk.mcap"
    run(RunRequest(profile="flat", duration_s=1.5, log=str(path)))
    return path


def _messages(path: Path) -> dict[str, list[tuple[object, int, dict]]]:
    out: dict[str, list[tuple[object, int, dict]]] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            out.setdefault(channel.topic, []).append((schema, message.log_time, json.loads(message.data)))
    return out


def _time(obj: object) -> int:
    assert isinstance(obj, dict) and set(obj) == {"sec", "nsec"}
    assert type(obj["sec"]) is int and type(obj["nsec"]) is int and 0 <= obj["nsec"] <= 999_999_999
    return obj["sec"] * 1_000_000_000 + obj["nsec"]


def _vec(obj: object, keys: str) -> list[float]:
    assert isinstance(obj, dict) and set(obj) == set(keys), obj
    assert all(type(obj[k]) in (int, float) for k in keys)
    return [float(obj[k]) for k in keys]


def _pose(obj: object) -> None:
    assert isinstance(obj, dict) and set(obj) == {"position", "orientation"}
    _vec(obj["position"], "xyz")
    q = _vec(obj["orientation"], "xyzw")
    assert abs(np.linalg.norm(q) - 1) < 1e-4


def test_frame_transforms_follow_foxglove_and_the_trunk_moves(sim_log: Path) -> None:
    by_topic = _messages(sim_log)
    tfs = by_topic["/amos/body/tf"]
    assert all(s.name == "foxglove.FrameTransforms" and s.encoding == "jsonschema" for s, _, _ in tfs)
    steps = len(by_topic["/amos/body/pose"])
    assert len(tfs) == -(-steps // TF_EVERY_STEPS)  # every TF_EVERY_STEPS-th step, from the first
    trunk = []
    start_ns = int(open_log(sim_log).run["log_start_ns"])
    for _, log_time, msg in tfs:
        assert set(msg) == {"transforms"}
        children = set()
        for tr in msg["transforms"]:
            assert set(tr) == {"timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"}
            assert _time(tr["timestamp"]) == log_time
            assert isinstance(tr["parent_frame_id"], str) and isinstance(tr["child_frame_id"], str)
            _vec(tr["translation"], "xyz")
            assert abs(np.linalg.norm(_vec(tr["rotation"], "xyzw")) - 1) < 1e-4
            assert tr["parent_frame_id"] == "world" or tr["parent_frame_id"] in children  # a tree, root first
            children.add(tr["child_frame_id"])
        first = msg["transforms"][0]
        assert first["parent_frame_id"] == "world" and first["child_frame_id"] == "centre"
        trunk.append(_vec(first["translation"], "xyz"))
        assert {"R1_foot", "L3_tibia", "front"} <= children
        assert log_time >= start_ns
    trunk_xy = np.array(trunk)[:, :2]
    assert np.linalg.norm(np.diff(trunk_xy, axis=0), axis=1).max() > 0  # the trunk moves between steps
    assert np.linalg.norm(trunk_xy[-1] - trunk_xy[0]) > 0.005
    # log times are real: the wall clock at the start plus the run's time, not seconds since 1970
    assert start_ns > 1_600_000_000 * 10**9
    assert (tfs[1][1] - tfs[0][1]) == pytest.approx(TF_EVERY_STEPS * 0.0372e9, abs=1)


def test_scene_update_follows_foxglove_once_at_the_start(sim_log: Path) -> None:
    by_topic = _messages(sim_log)
    (schema, log_time, scene), = by_topic["/amos/scene"]  # fmt: skip
    assert schema.name == "foxglove.SceneUpdate"
    assert log_time == by_topic["/amos/sensors"][0][1]  # with the first step
    assert set(scene) == {"deletions", "entities"} and scene["deletions"] == []
    frames = {e["frame_id"] for e in scene["entities"]}
    assert {"world", "centre", "R1_foot", "L2_tibia"} <= frames
    kinds: dict[str, int] = {}
    for e in scene["entities"]:
        assert set(e) == {"timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
                          *SCENE_PRIMITIVES}  # fmt: skip
        assert set(SCENE_PRIMITIVES) == {"arrows", "cubes", "spheres", "cylinders", "lines", "triangles",
                                         "texts", "models"}  # fmt: skip
        assert e["frame_locked"] is True and _time(e["timestamp"]) == log_time
        for cube in e["cubes"] + e["spheres"]:
            assert set(cube) == {"pose", "size", "color"}
            _pose(cube["pose"])
            assert min(_vec(cube["size"], "xyz")) > 0
            assert all(0 <= c <= 1 for c in _vec(cube["color"], "rgba"))
        for cyl in e["cylinders"]:
            assert set(cyl) == {"pose", "size", "bottom_scale", "top_scale", "color"}
            _pose(cyl["pose"])
        for name in ("cubes", "spheres", "cylinders", "triangles"):
            kinds[name] = kinds.get(name, 0) + len(e[name])
    foot = next(e for e in scene["entities"] if e["frame_id"] == "R1_foot")
    assert len(foot["spheres"]) == 1  # the foot is a sphere
    assert kinds["cubes"] >= 3 and kinds["cylinders"] >= 18  # trunk boxes, ground patch; leg segments


def test_pose_feet_joints_are_named_and_the_pose_feeds_the_path_panel(sim_log: Path) -> None:
    by_topic = _messages(sim_log)
    schema, _, pose = by_topic["/amos/body/pose"][0]
    assert schema.name == "foxglove.PoseInFrame" and pose["frame_id"] == "world"
    _pose(pose["pose"])
    _, _, feet = by_topic["/amos/body/feet"][5]
    assert set(feet) == {"step", "t", "R1", "R2", "R3", "L1", "L2", "L3"}
    assert all(set(feet[leg]) == {"x", "y", "z", "force_n"} for leg in ("R1", "L3"))
    assert sum(feet[leg]["force_n"] for leg in ("R1", "R2", "R3", "L1", "L2", "L3")) > 10  # it stands
    _, _, joints = by_topic["/amos/body/joints"][5]
    assert set(joints) == {"step", "t", *MOTOR_NAMES}
    _, _, sensors = by_topic["/amos/sensors"][5]
    assert set(sensors["R1"]) == {"foot_contact", "ir"} and set(sensors["joint_angles"]) == set(MOTOR_NAMES)
    from amosctl.view.series import read_series

    path = read_series(sim_log).pose
    assert path is not None and path.t[0] == 0.0 and len(path.t) == len(by_topic["/amos/body/pose"])


def test_format_1_log_still_reads(logdata) -> None:
    reader = open_log(V1_LOG)
    assert reader.format == "1" and reader.start_ns == 0
    steps = list(reader.steps())
    assert [s.step for s in steps] == list(range(12))
    for rec in steps:
        sensors, command, snap = logdata.make_step(rec.step)
        assert rec.t == rec.step * logdata.step_s
        assert logdata.same_bits(rec.sensors.foot_contact, sensors.foot_contact)
        assert logdata.same_bits(rec.sensors.inclinometer_deg, sensors.inclinometer_deg)
        assert logdata.same_bits(rec.command.values, command.values)
        assert (rec.sensors.joint_angles is None) == (sensors.joint_angles is None)
        if sensors.joint_angles is not None:
            assert logdata.same_bits(rec.sensors.joint_angles, sensors.joint_angles)
        assert logdata.same_bits([rec.snapshot[n] for n in logdata.names[:8]], snap[:8])
    (frame,) = reader.frames()
    assert frame.t == pytest.approx(5 * logdata.step_s) and frame.decode().pixels.shape == (8, 8, 3)
    assert [e.t for e in reader.events()] == pytest.approx([0.0, 5 * logdata.step_s, 10 * logdata.step_s])
    assert reader.summary().start_t == 0.0 and reader.scene() is None


def test_replay_check_reproduces_a_format_2_log(sim_log: Path) -> None:
    from amosctl.app import ReplayRequest, replay

    check = replay(ReplayRequest(str(sim_log)))
    assert check.reproduced and check.steps > 30
