"""calibrate-joints on the virtual bus: servos whose horns sit off by a known number of ticks, one mounted
the other way round, and a scripted user who jogs each joint to the limit the prompt names. The body file
written must hold the planted zero ticks and directions, and load as a body."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from bus_helpers import leg_spec, served

from amosctl.app.bus import (
    CalibrateJointsRequest,
    Jog,
    JointPrompt,
    Record,
    Reply,
    bus_section,
    calibrate_joints,
)
from amosctl.body import load_body, resolve_body
from amosctl.body.bus import BusSpec
from amosctl.drivers.bus.models import servo_model
from amosctl.errors import ConfigError

pytestmark = pytest.mark.slow

PLANTED = {"TR0": (512 + 37, 1), "CR1": (512 - 60, 1), "FL2": (512 + 25, 1)}
"""Motor -> the true (zero_tick, direction); the body file says (512, +-1) for all (FL2's file direction
is -1: the servo is really mounted the other way round)."""
TOLERANCE_TICKS = 4
"""The joint stops a few ticks short of a limit under the leg's weight (the servo's PD loop): ~1.2 deg."""


def body_file(tmp_path: Path) -> Path:
    text = resolve_body("amos2").read_text()
    path = tmp_path / "amos2-bus.toml"
    # unpaced jogs: a read follows a sync write while the virtual bus still steps the physics
    path.write_text(text.rstrip() + "\n\n" + bus_section(leg_spec("dynamixel1", timeout_ms=200)))
    return path


def scripted_user(truth: dict[str, tuple[int, int]], asked: list[JointPrompt]):
    """Jogs to the tick where the real servo is at the prompt's angle, then records; as a person watching
    the leg would (they see the joint, not the ticks)."""
    tpd = servo_model("AX-12A").ticks_per_deg

    def answer(p: JointPrompt) -> Reply:
        asked.append(p)
        zero, direction = truth[p.motor]
        target = int(round(zero + direction * p.deg * tpd))
        if abs(p.present_tick - target) > 2 and sum(1 for a in asked if a.motor == p.motor) < 6:
            return Jog(target - p.present_tick)
        return Record()

    return answer


def test_calibrate_joints_recovers_planted_offsets_and_directions(tmp_path: Path) -> None:
    path = body_file(tmp_path)
    spec = load_body(path).bus
    assert spec is not None
    truth = {name: (e.zero_tick, e.direction) for name, e in spec.servos.items()} | PLANTED
    out = tmp_path / "calibrated.toml"
    asked: list[JointPrompt] = []
    with served(spec, truth=truth) as s:
        request = CalibrateJointsRequest(s.bus.path, str(path), out, tuple(PLANTED), pace=False)
        result = calibrate_joints(request, scripted_user(truth, asked))
    assert {p.motor for p in asked} == set(PLANTED)
    calibrated = load_body(out).bus
    assert calibrated is not None
    for name, (zero, direction) in PLANTED.items():
        entry = calibrated.servos[name]
        assert entry.direction == direction, name
        assert abs(entry.zero_tick - zero) <= TOLERANCE_TICKS, (name, entry.zero_tick, zero)
    assert calibrated.servos["TL0"] == spec.servos["TL0"]  # the joints not asked for are unchanged
    assert max(j.mismatch_deg for j in result.joints) < 2.0
    assert out.read_text().startswith("# body file; [bus] calibrated by amosctl calibrate-joints")
    assert "[trunk]" in out.read_text()  # the rest of the body file is kept


def test_the_body_file_is_not_overwritten_without_force(tmp_path: Path) -> None:
    path = body_file(tmp_path)
    before = path.read_text()
    request = CalibrateJointsRequest("/dev/null", str(path), None, ("TR0",), pace=False)
    with pytest.raises(ConfigError) as exc:
        calibrate_joints(request, lambda p: Record())
    assert "--force" in str(exc.value) or "amosctl" in str(exc.value)
    assert path.read_text() == before


def test_the_written_bus_section_keeps_every_field_of_the_shipped_phantomx() -> None:
    shipped = load_body("phantomx").bus
    assert shipped is not None and shipped.compliance_slope == 128
    again = BusSpec.model_validate(tomllib.loads(bus_section(shipped))["bus"])
    assert again == shipped  # compliance slope, timeout and all 18 servos survive calibrate-joints' rewrite
