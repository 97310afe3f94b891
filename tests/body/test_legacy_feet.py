"""The feet became body facts: ``[sim.foot]`` keys of old profiles and logs follow the equal-or-error rule,
and a log recorded before still reads and replays (docs/bodies.md#old-profiles-and-logs)."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from amosctl.app import ReplayRequest, replay
from amosctl.app.compose import profile_from_log
from amosctl.body import body_of_log, load_body
from amosctl.body.legacy import upgrade_body_data
from amosctl.body.model import Body
from amosctl.errors import ConfigError
from amosctl.paths import resolve
from amosctl.profile import profile_from_dump
from amosctl.runtime.log import open_log
from amosctl.tomlconfig import load_toml, parse_toml, validate

PRE_FEET_LOG = Path(__file__).parent / "data" / "pre-feet-phantomx.mcap"
"""Written by amosctl before the feet were body facts: ``amosctl run --profile phantomx --world flat
--duration 0.08`` (3 steps); its profile_json has ``sim.foot`` with ``spring = false``, its body_toml no
``[feet]``."""

OLD_FOOT = {
    "spring": True,
    "stiffness_n_per_m": 2000.0,
    "travel_m": 0.005,
    "preload_n": 2.0,
    "damping_n_s_per_m": 5.0,
    "stop_timeconst_s": 0.004,
    "full_contact_force_n": 8.0,
}
"""``[sim.foot]`` as every log's profile_json held it before (the old FootConfig's values: AMOS II's)."""


def _dump(body: str = "amos2", **foot: Any) -> dict[str, Any]:
    return {"run": {"body": body}, "sim": {"foot": {**OLD_FOOT, **foot}}}


def _error(dump: dict[str, Any]) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        profile_from_dump(dump, "old.mcap (profile_json)")
    return info.value


def test_old_foot_keys_equal_to_amos2_are_dropped() -> None:
    profile = profile_from_dump(_dump(), "old.mcap (profile_json)")
    assert "foot" not in profile.sim.model_dump()


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("stiffness_n_per_m", 3000.0, "feet.stiffness_n_per_m"),
        ("travel_m", 0.004, "feet.travel_m"),
        ("stop_timeconst_s", 0.01, "feet.stop_timeconst_s"),
        ("full_contact_force_n", 10.0, "sensors.foot_switch.full_contact_force_n"),
        ("spring", False, "feet.spring"),
    ],
)
def test_an_old_foot_key_that_differs_from_amos2_is_an_error_naming_the_body_field(
    key: str, value: object, field: str
) -> None:
    error = _error(_dump(**{key: value}))
    assert error.field == f"sim.foot.{key}"
    assert field in str(error) and "old.mcap" in str(error)


def test_on_a_rigid_body_a_spring_is_an_error_and_what_did_nothing_is_dropped() -> None:
    error = _error(_dump("phantomx"))
    assert error.field == "sim.foot.spring" and "feet.spring = False" in str(error)
    # spring off: its numbers did nothing, nor did the switch's force on a body sensing load
    profile_from_dump(_dump("phantomx", spring=False, stiffness_n_per_m=1.0, full_contact_force_n=99.0), "x")


def test_an_unknown_old_foot_key_is_an_error() -> None:
    error = _error(_dump(stiffness=2000.0))
    assert error.field == "sim.foot.stiffness" and "stiffness_n_per_m" in (error.allowed or "")


def test_a_log_recorded_before_the_feet_were_body_facts_reads_and_replays() -> None:
    run = open_log(PRE_FEET_LOG).run
    assert "feet" not in parse_toml(run["body_toml"], "body_toml")
    body = body_of_log(run, str(PRE_FEET_LOG))
    shipped = load_body("phantomx")
    assert body.feet == shipped.feet and body.sensors.foot_switch is None  # the rigid tip its sim.foot said
    # the rest is the body of its day: since then only the servo's slope (kp, and the bus writing it) and
    # the contact threshold changed
    assert (body.servo.kp_nm_per_rad, body.sensors.load_contact.off_fraction) == (4.2, 0.1)  # type: ignore[union-attr]
    assert body.bus is not None and body.bus.compliance_slope is None
    newer = {"servo": shipped.servo, "sensors": shipped.sensors, "bus": shipped.bus}
    assert body.model_copy(update=newer) == shipped
    profile, _ = profile_from_log(run, str(PRE_FEET_LOG))
    assert profile.run.body == "phantomx"
    check = replay(ReplayRequest(str(PRE_FEET_LOG)))
    assert check.reproduced and check.compared_steps == 3 and check.max_abs_diff == 0.0


def _old_body_data(name: str) -> dict[str, Any]:
    """A shipped body file's data as a log's body_toml held it before: no [feet], no foot switch."""
    data = load_toml(resolve("bodies", name))
    del data["feet"]
    data["sensors"].pop("foot_switch", None)
    return data


def test_an_old_body_toml_gets_the_feet_its_run_used() -> None:
    amos2 = _old_body_data("amos2")
    upgrade_body_data(amos2, {"profile_json": json.dumps(_dump())}, "old.mcap", load_body("amos2"))
    assert validate(Body, amos2) == load_body("amos2")
    # `run --body phantomx` on the flat profile: the run had AMOS II's spring, the log's body says so
    phantomx = _old_body_data("phantomx")
    upgrade_body_data(phantomx, {"profile_json": json.dumps(_dump())}, "old.mcap", load_body("amos2"))
    feet = validate(Body, phantomx).feet
    assert feet.spring and feet.spring_numbers() == load_body("amos2").feet.spring_numbers()


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d["feet"].pop("travel_m"), "feet"),
        (lambda d: d["feet"].update(spring=False), "feet"),
        (lambda d: d["sensors"].pop("foot_switch"), "sensors"),
        (lambda d: d.pop("feet"), "feet"),
    ],
)
def test_a_body_file_must_say_its_feet_and_its_switch_model(change: Any, field: str, tmp_path: Path) -> None:
    data = copy.deepcopy(load_toml(resolve("bodies", "amos2")))
    change(data)
    with pytest.raises(ConfigError) as info:
        validate(Body, data, file=tmp_path / "mine.toml")
    assert (info.value.field or "").startswith(field)


def test_a_load_sensing_body_has_no_foot_switch() -> None:
    data = load_toml(resolve("bodies", "phantomx"))
    data["sensors"]["foot_switch"] = {"full_contact_force_n": 8.0}
    with pytest.raises(ConfigError) as info:
        validate(Body, data)
    assert (info.value.field or "").startswith("sensors")
