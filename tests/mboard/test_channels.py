"""The sensor channel table: one name per sensor, and every name leads to its wiring entry and its value."""

from __future__ import annotations

import dataclasses

import numpy as np

from amosctl.drivers.mboard import MBoardCodec, load_mboard_config
from amosctl.drivers.mboard.channels import READING_FIELDS, SENSOR_CHANNELS
from amosctl.drivers.mboard.health import StuckMonitor
from amosctl.robot import SensorReading


def test_names_are_unique_and_cover_every_sensor_field_of_a_reading() -> None:
    names = [c.name for c in SENSOR_CHANNELS]
    assert len(set(names)) == len(names) == 6 + 2 + 6 + 3 + 1 + 2
    assert names[0] == "foot_contact.R1" and "ultrasonic.left" in names and names[-1] == "inclinometer.pitch"
    fields = {f.name for f in dataclasses.fields(SensorReading)} - {"t", "joint_angles", "camera"}
    assert set(READING_FIELDS) == fields


def test_each_channel_reads_back_the_value_encoded_for_it() -> None:
    config = load_mboard_config({"sensors": {"inclinometer": {"installed": True}}})
    codec = MBoardCodec(config)
    wired = codec.wired_channels()
    assert set(codec.channel_names().values()) == {c.name for c in wired.values()}
    reading = SensorReading(
        foot_contact=np.linspace(0.1, 0.9, 6),
        ultrasonic=np.array([0.3, 0.6]),
        ir=np.linspace(0.2, 0.7, 6),
        current_a=1.5,
        inclinometer_deg=np.array([4.0, -6.0]),
        light=np.array([0.2, 0.5, 0.8]),
    )
    decoded = codec.decode_reply(codec.encode_reply(reading)).reading
    for number, channel in wired.items():
        spec = channel.spec(config.sensors)
        assert spec.channel == number
        step = 0.6 if channel.unit == "A" else 1.5 if channel.unit == "deg" else 0.02  # one byte of scale
        assert abs(channel.value(decoded) - channel.value(reading)) <= step, channel.name


def test_an_inclinometer_that_is_not_fitted_is_named_so() -> None:
    names = MBoardCodec(load_mboard_config()).channel_names()
    assert {n for n in names.values() if n.startswith("inclinometer")} == {
        "inclinometer.roll (not installed)",
        "inclinometer.pitch (not installed)",
    }


def test_the_stuck_monitor_watches_channels_by_the_same_names() -> None:
    stuck = {"light": {"middle": {"stuck_steps": 2}}, "current": {"stuck_steps": 2}}
    config = load_mboard_config({"sensors": stuck})
    monitor = StuckMonitor(config)
    raw = np.full(32, 100, dtype=np.uint8)
    assert monitor.update(raw) == ()
    assert set(monitor.update(raw)) == {"light.middle", "current"}
