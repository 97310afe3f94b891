"""A written log reads back whole and bit-exact, with the mcap library itself and with our reader."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from amosctl.robot import LEG_NAMES, MOTOR_NAMES, CameraFrame, MotorCommand, SensorReading
from amosctl.runtime.log import LogConfig, LogError, LogWriter, active_path, open_log
from amosctl.runtime.log.codec import StepEncoder, decode_controller

N = 400


def _nan_from_null(x: object) -> float:
    """Independent decoding of our number convention, straight from json.loads output."""
    return float("nan") if x is None else float(x)


def test_mcap_library_reads_whole_log_with_crcs(small_log: Path, logdata) -> None:
    with open(small_log, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        by_topic: dict[str, list[dict]] = {}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["amosctl.run"]["profile"] == "flat"
    assert meta["amosctl.run"]["seed"] == "7"
    assert json.loads(meta["amosctl.run"]["snapshot_names"]) == logdata.names
    assert [len(by_topic[t]) for t in ("/amos/sensors", "/amos/motors", "/amos/controller")] == [N, N, N]
    assert len(by_topic["/amos/events"]) == len(range(0, N, 40))
    for k in range(N):
        sensors, command, snap = logdata.make_step(k)
        s_msg, m_msg, c_msg = (by_topic[t][k] for t in ("/amos/sensors", "/amos/motors", "/amos/controller"))
        assert s_msg["step"] == m_msg["step"] == c_msg["step"] == k
        assert s_msg["t"] == k * logdata.step_s
        # format 2: every value named (docs/logging.md#named-fields), so Foxglove plots read as names
        feet = [_nan_from_null(s_msg[leg]["foot_contact"]) for leg in LEG_NAMES]
        assert logdata.same_bits(feet, sensors.foot_contact)
        light = [_nan_from_null(s_msg["light"][n]) for n in ("left", "middle", "right")]
        assert logdata.same_bits(light, sensors.light)
        assert logdata.same_bits([_nan_from_null(m_msg[n]) for n in MOTOR_NAMES], command.values)
        assert logdata.same_bits([_nan_from_null(c_msg[n]) for n in logdata.names], snap)
        assert ("joint_angles" in s_msg) == (sensors.joint_angles is not None)


def test_our_reader_reads_back_bit_exact(small_log: Path, logdata) -> None:
    reader = open_log(small_log)
    steps = list(reader.steps())
    assert [s.step for s in steps] == list(range(N))
    n_nonfinite = 0
    for rec in steps:
        sensors, command, snap = logdata.make_step(rec.step)
        assert rec.t == rec.step * logdata.step_s
        assert rec.sensors.t == sensors.t
        for name in ("foot_contact", "ultrasonic", "ir", "inclinometer_deg", "light"):
            assert logdata.same_bits(getattr(rec.sensors, name), getattr(sensors, name)), name
        assert logdata.same_bits([rec.sensors.current_a], [sensors.current_a])
        if sensors.joint_angles is None:
            assert rec.sensors.joint_angles is None
        else:
            assert logdata.same_bits(rec.sensors.joint_angles, sensors.joint_angles)
        assert logdata.same_bits(rec.command.values, command.values)
        assert list(rec.snapshot) == logdata.names
        assert logdata.same_bits(np.array(list(rec.snapshot.values())), snap)
        n_nonfinite += int(not np.isfinite(snap).all())
    # the awkward values were really exercised: steps k = 3 mod 7 whose awkward pick is NaN or +/-inf
    assert n_nonfinite == sum(1 for k in range(N) if k % 7 == 3 and k % 9 in (0, 1, 2))
    assert reader.run["driver"] == "sim" and reader.run["version"]
    summary = reader.summary()
    assert summary.steps == N and summary.complete and summary.damage is None
    assert summary.duration_s == pytest.approx((N - 1) * logdata.step_s, abs=1e-9)
    events = list(reader.events())
    assert [e.data["k"] for e in events] == list(range(0, N, 40))
    assert events[1].kind == "gait_switch" and events[1].t == 40 * logdata.step_s


def test_infinities_keep_their_sign_and_json_stays_valid() -> None:
    enc = StepEncoder(["a", "b", "c", "d"])
    payload = enc.controller(3, np.array([np.inf, -np.inf, np.nan, -0.0]))
    # strict JSON: no NaN/Infinity tokens (JavaScript's JSON.parse would reject them)
    json.loads(payload, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    step, values = decode_controller(payload)
    assert step == 3
    assert values["a"] == np.inf and values["b"] == -np.inf and np.isnan(values["c"])
    assert np.signbit(values["d"])


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True), min_size=1, max_size=40)
)
def test_any_float64_round_trips(values: list[float]) -> None:
    names = [f"x{i}" for i in range(len(values))]
    arr = np.array(values, dtype=np.float64)
    _step, back = decode_controller(StepEncoder(names).controller(0, arr))
    out = np.array([back[n] for n in names])
    nan = np.isnan(arr)
    assert np.array_equal(np.isnan(out), nan)
    assert np.array_equal(out[~nan].view(np.int64), arr[~nan].view(np.int64))


def test_active_file_while_writing_and_rename_on_close(tmp_path: Path, logdata) -> None:
    path = tmp_path / "run.mcap"
    w = LogWriter(path, {"seed": "1"}, logdata.names)
    s, c, snap = logdata.make_step(0)
    w.write_step(0, 0.0, s, c, snap)
    assert active_path(path).exists() and not path.exists()
    w.close()
    w.close()  # idempotent
    assert path.exists() and not active_path(path).exists()
    assert [r.step for r in open_log(path).steps()] == [0]
    with pytest.raises(RuntimeError):
        w.write_step(1, 0.1, s, c, snap)


def test_context_manager_finishes_log_on_exception(tmp_path: Path, logdata) -> None:
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyError), LogWriter(path, {}, logdata.names) as w:
        for k in range(5):
            s, c, snap = logdata.make_step(k)
            w.write_step(k, k * 0.0372, s, c, snap)
        raise KeyError("boom")
    assert open_log(path).summary().steps == 5


def test_frames_are_foxglove_compressed_images(tmp_path: Path, logdata) -> None:
    rng = np.random.default_rng(3)
    # smooth image so JPEG error is small; PNG must be exact
    yy, xx = np.mgrid[0:120, 0:160]
    img = np.stack([xx * 1.5, yy * 2.0, (xx + yy) * 0.9], axis=-1).astype(np.uint8)
    noisy = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    for fmt in ("jpeg", "png"):
        path = tmp_path / f"cam_{fmt}.mcap"
        start = 1_700_000_000_250_000_000  # log times are the wall clock at the start plus the run's time
        with LogWriter(path, {}, logdata.names, LogConfig(frame_format=fmt), start_ns=start) as w:
            w.write_frame(0.5, CameraFrame(img, 0.49))
            w.write_frame(1.0, CameraFrame(noisy, 1.25))
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            cams = [(s, m) for s, c, m in reader.iter_messages() if c.topic == "/amos/camera"]
        assert cams[0][0].name == "foxglove.CompressedImage" and cams[0][0].encoding == "jsonschema"
        msg = json.loads(cams[0][1].data)
        assert set(msg) == {"timestamp", "frame_id", "data", "format"}
        assert msg["timestamp"] == {"sec": 1_700_000_000, "nsec": 740_000_000} and msg["format"] == fmt
        assert cams[0][1].log_time == start + 500_000_000
        frames = list(open_log(path).frames())
        assert [f.t for f in frames] == [0.5, 1.0]
        decoded = [f.decode() for f in frames]
        assert decoded[0].pixels.shape == img.shape and decoded[1].t == 1.25
        err = np.abs(decoded[0].pixels.astype(int) - img.astype(int)).mean()
        if fmt == "png":
            assert np.array_equal(decoded[0].pixels, img) and np.array_equal(decoded[1].pixels, noisy)
        else:
            assert err < 3.0  # JPEG q90 of a smooth gradient, in RGB order (a BGR swap would be ~40)


# Foxglove's JSON Schema parser (foxglove/studio packages/mcap-support parseJsonSchema.ts) accepts, per
# field, exactly one of these types; arrays of these scalar types or of objects; objects need "properties";
# the only contentEncoding is base64 on strings. Anything else makes the channel unreadable in Foxglove.
FOXGLOVE_FIELD_TYPES = {"boolean", "string", "number", "integer", "object", "array"}


def _check_foxglove_compatible(schema: dict, where: str) -> None:
    assert schema.get("type") == "object", where
    assert isinstance(schema.get("properties"), dict), f"{where}: object without properties"
    for name, field in schema["properties"].items():
        path = f"{where}.{name}"
        assert "$ref" not in field and "oneOf" not in field, path
        assert field.get("type") in FOXGLOVE_FIELD_TYPES, f"{path}: type {field.get('type')!r}"
        if field["type"] == "object":
            _check_foxglove_compatible(field, path)
        elif field["type"] == "array":
            item = field["items"]
            assert item.get("type") in FOXGLOVE_FIELD_TYPES - {"array"}, path
            if item["type"] == "object":
                _check_foxglove_compatible(item, path)
        elif field["type"] == "string":
            assert field.get("contentEncoding") in (None, "base64"), path


# our number convention: null stands for NaN, so a "number" field may hold null
_NULL_IS_NUMBER = jsonschema.Draft202012Validator.TYPE_CHECKER.redefine(
    "number",
    lambda checker, x: x is None or jsonschema.Draft202012Validator.TYPE_CHECKER.is_type(x, "number"),
)
_Validator = jsonschema.validators.extend(jsonschema.Draft202012Validator, type_checker=_NULL_IS_NUMBER)


def test_every_channel_schema_is_valid_and_describes_its_messages(tmp_path: Path, logdata) -> None:
    path = tmp_path / "all.mcap"
    with LogWriter(path, {}, logdata.names) as w:
        for k in range(4):
            s, c, snap = logdata.make_step(k + 2)  # k+2 = 3 -> awkward values; odd k+2 -> joint angles
            w.write_step(k, k * 0.0372, s, c, snap)
        w.write_event(
            0.05, "fault", {"joint": "TR0", "mode": "limp", "x": float("nan"), "v": [1.0, float("inf")]}
        )
        w.write_frame(0.06, CameraFrame(np.zeros((8, 8, 3), np.uint8), 0.06))
    seen: set[str] = set()
    nulls = 0
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            doc = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(doc)
            _check_foxglove_compatible(doc, schema.name)
            assert doc["title"] == schema.name and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            obj = json.loads(message.data)
            _Validator(doc).validate(obj)
            if "required" in doc:
                missing = set(doc["properties"]) - set(obj)
                if channel.topic == "/amos/sensors" and "joint_angles" not in obj:
                    # documented: left out when the body reports none
                    why = doc["properties"]["joint_angles"]["description"]
                    assert "absent when the body reports none" in why
                    missing.discard("joint_angles")
                assert not missing and set(obj) <= set(doc["properties"]), channel.topic
            nulls += message.data.count(b"null")
            seen.add(channel.topic)
    assert seen == {"/amos/sensors", "/amos/motors", "/amos/controller", "/amos/events", "/amos/camera"}
    assert nulls >= 2  # NaN really was in the messages validated above


def test_wrong_field_fails_schema_validation() -> None:
    """Control for the test above: the schemas are strict enough to reject a misnamed or missing field."""
    from amosctl.runtime.log.schemas import motors_schema

    good = {"step": 1, **dict.fromkeys(MOTOR_NAMES, 0.0)}
    _Validator(motors_schema()).validate(good)
    misnamed = {**good, "TR9": 0.0}
    del misnamed["TR0"]
    short = dict(good)
    del short["BJ"]
    no_step = dict(good)
    del no_step["step"]
    for bad in (misnamed, short, no_step, {**good, "TR0": "x"}):
        with pytest.raises(jsonschema.ValidationError):
            _Validator(motors_schema()).validate(bad)


def test_bad_arguments_are_rejected(tmp_path: Path, logdata) -> None:
    with pytest.raises(ValueError, match="duplicate"):
        LogWriter(tmp_path / "a.mcap", {}, ["x", "x"])
    with pytest.raises(ValueError, match="reserved"):
        LogWriter(tmp_path / "b.mcap", {}, ["step"])
    with LogWriter(tmp_path / "c.mcap", {}, ["x"]) as w:
        with pytest.raises(ValueError, match="shape"):
            w.write_step(0, 0.0, SensorReading(), MotorCommand.neutral(), np.zeros(2))
        # 22 = t, sensor_t, 6 foot contacts, 2 ultrasonic, 6 IR, current, 2 inclinometer, 3 light
        with pytest.raises(ValueError, match="expected 22 numbers, got 21"):
            w.write_step(0, 0.0, SensorReading(foot_contact=np.zeros(5)), MotorCommand.neutral(), np.zeros(1))
        with pytest.raises(ValueError, match="log time"):
            w.write_step(0, float("nan"), SensorReading(), MotorCommand.neutral(), np.zeros(1))


def test_writer_error_names_the_file(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(LogError, match="cannot create"):
        LogWriter(blocker / "sub" / "run.mcap", {}, ["x"])


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_other_compressions_round_trip(tmp_path: Path, logdata, compression: str) -> None:
    path = logdata.write_log(tmp_path / f"{compression}.mcap", 60, config=LogConfig(compression=compression))
    with open(path, "rb") as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == 3 * 60 + 2
    steps = list(open_log(path).steps())
    assert len(steps) == 60
    assert logdata.same_bits(steps[59].command.values, logdata.make_step(59)[1].values)


def test_event_data_conventions(tmp_path: Path, logdata) -> None:
    path = tmp_path / "ev.mcap"
    data = {
        "leg": "R2",
        "count": np.int64(3),
        "x": np.float64(0.1),
        "gone": float("nan"),
        "v": np.array([1.5, -np.inf]),
    }
    with LogWriter(path, {}, logdata.names) as w:
        w.write_event(2.5, "searching_onset", data)
    (event,) = open_log(path).events()
    assert event.t == 2.5 and event.kind == "searching_onset"
    assert event.data == {"leg": "R2", "count": 3, "x": 0.1, "gone": None, "v": [1.5, -np.inf]}


def test_leftover_active_file_is_never_overwritten(tmp_path: Path, logdata) -> None:
    path = tmp_path / "run.mcap"
    active_path(path).write_bytes(b"a killed run's data")
    with pytest.raises(LogError, match="amosctl recover"):
        LogWriter(path, {}, logdata.names)
    assert active_path(path).read_bytes() == b"a killed run's data"
    active_path(path).unlink()
    for n in (3, 2):  # a finished log of the same name is replaced
        logdata.write_log(path, n)
    assert open_log(path).summary().steps == 2
