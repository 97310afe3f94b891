"""The wiring is data: shipped tables load, a profile's [mboard] keys override them, and a bad table is
a ConfigError naming the file and the dotted key."""

from __future__ import annotations

from pathlib import Path

import pytest

from amosctl.drivers.mboard import MBoardConfig, load_mboard_config, shipped_wirings
from amosctl.drivers.mboard.wiring import WIRINGS_DIR
from amosctl.errors import ConfigError


def test_shipped_wirings_and_short_names() -> None:
    assert shipped_wirings() == ["amos2-v1", "amos2-v2"]
    assert load_mboard_config(wiring="v1").revision == "v1"
    assert load_mboard_config(wiring="amos2-v2").revision == "v2"
    default = MBoardConfig()  # what a profile without [mboard] gets
    assert default.wiring == "amos2-v2" and default.baud == 57600 and default.ctr_offset == -0.1
    assert MBoardConfig.model_validate(default.model_dump()) == default  # a log's dump rebuilds it


def test_overrides_merge_key_by_key() -> None:
    config = load_mboard_config({"motors": {"TR0": {"at_minus": 240}}, "port": "/dev/ttyUSB0"})
    assert (config.motors["TR0"].channel, config.motors["TR0"].at_minus, config.motors["TR0"].at_plus) == (
        22,
        240,
        6,
    )
    assert config.motors["TR1"].at_minus == 243 and config.port == "/dev/ttyUSB0"


@pytest.mark.parametrize(
    ("overrides", "field", "text"),
    [
        ({"motors": {"TR0": {"channel": 33}}}, "mboard.motors.TR0.channel", "less than or equal to 32"),
        ({"motors": {"TR0": {"chanel": 3}}}, "mboard.motors.TR0.chanel", "unknown key"),
        (
            {"motors": {"TR3": {"channel": 3, "at_minus": 1, "at_plus": 2}}},
            "mboard.motors",
            "unknown motor 'TR3'",
        ),
        ({"motors": {"TR0": {"channel": 26}}}, "mboard.motors", "share servo channel 26"),
        ({"motors": {"BJ": {"at_plus": 250}}}, "mboard.motors.BJ", "must differ"),
        ({"sensors": {"ir": {"R2": {"raw_at_1": 5}}}}, "mboard.sensors.ir.R2", "must differ"),
        ({"baud": 0}, "mboard.baud", ">= 1200"),
        ({"park_pose": [0.0] * 18}, "mboard.park_pose", "needs 19 values"),
        ({"wiring": "v3"}, "mboard.wiring", "amos2-v1, amos2-v2"),
    ],
)
def test_bad_values_name_the_file_and_key(overrides: dict, field: str, text: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_mboard_config(overrides, file="profiles/mine.toml")
    assert info.value.field == field
    assert text in str(info.value)
    if field != "mboard.wiring":
        assert str(info.value).startswith("profiles/mine.toml: mboard.")


def test_a_user_wiring_file(tmp_path: Path) -> None:
    mine = tmp_path / "mine.toml"
    mine.write_text((WIRINGS_DIR / "amos2-v1.toml").read_text().replace("channel = 27\n", "channel = 28\n"))
    assert load_mboard_config(wiring=str(mine)).sensors.current.channel == 28
    with pytest.raises(ConfigError, match="wiring file not found"):
        load_mboard_config(wiring=str(tmp_path / "missing.toml"))
