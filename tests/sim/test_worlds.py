"""Worlds as data: every shipped world builds, malformed files are rejected with file and field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from amosctl.drivers.sim import SimConfig, SimDriver, list_worlds, load_world
from amosctl.errors import ConfigError
from amosctl.robot import MotorCommand

REQUIRED = {
    "flat", "loose", "rough", "vegetated", "drop-1.5cm", "drop-2.5cm", "drop-3.5cm", "obstacles-2.5cm",
    "step-11cm", "platform-3.5cm", "platform-7cm", "light-source", "walls", "terrain-course",
}  # fmt: skip


def test_the_required_worlds_are_shipped() -> None:
    assert set(list_worlds()) >= REQUIRED


@pytest.mark.parametrize("name", sorted(list_worlds()))
def test_every_shipped_world_builds_and_the_robot_stands_on_it(name: str) -> None:
    sim = SimDriver(name)
    sim.open()
    sim.start()
    for _ in range(20):
        sim.write(MotorCommand(sim.config.stand.motor_values()))
    reading = sim.read()
    truth = sim.ground_truth()
    assert not truth.fell
    assert np.sum(reading.foot_contact >= 0.05) >= 5  # standing on its feet
    assert abs(truth.roll_deg) < 8 and abs(truth.pitch_deg) < 8
    assert sim.world.terrain_at(*truth.position_m[:2]) is not None


def test_drop_worlds_lower_the_ground_by_their_name() -> None:
    for cm in (1.5, 2.5, 3.5):
        world = load_world(f"drop-{cm}cm")
        tops = sorted({p.top_z for p in world.patches})
        assert tops[-1] - tops[0] == pytest.approx(cm / 100)


def test_platform_worlds_start_on_top() -> None:
    for cm in (3.5, 7):
        sim = SimDriver(f"platform-{cm}cm")
        sim.open()
        sim.start()
        platform = sim.world.objects[0]
        assert platform.center[2] + platform.size[2] / 2 == pytest.approx(cm / 100)
        # every foot stands on the platform top, not on the floor
        feet = [sim.d.xpos[sim.m.body(f"{leg}_foot").id] for leg in ("R1", "R2", "R3", "L1", "L2", "L3")]
        assert all(f[2] > cm / 100 for f in feet)


def test_terrain_course_runs_loose_rough_hard_in_a_row() -> None:
    world = load_world("terrain-course")
    order = [world.terrain_at(x, 0.0) for x in np.arange(0.0, 5.0, 0.25)]
    changes = [c for i, c in enumerate(order) if i == 0 or c != order[i - 1]]
    assert changes == ["loose", "rough", "hard"]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('[[patches]]\nterrain = "lava"\nx = [0, 1]\n', "patches.0.terrain"),
        ("[[patches]]\nx = [0, 1]\nfriction = -1\n", "patches.0.friction"),
        ("[[patches]]\nx = [0, 1]\ncolour = 3\n", "patches.0.colour"),
        ("[[patches]]\nx = [2, 1]\n", "patches.0"),
        ("[[patches]]\nx = [0, 1]\n[[objects]]\ncenter = [0, 0, 0]\nsize = [1, 0, 1]\n", "objects.0"),
        ("[[patches]]\nx = [0, 1]\n[start]\nyaw_deg = 999\n", "start.yaw_deg"),
        ("patches = []\n", "patches"),
    ],
)
def test_a_malformed_world_is_rejected_naming_file_and_field(tmp_path: Path, text: str, field: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        SimDriver(path)
    assert info.value.file == str(path)
    assert info.value.field == field
    assert str(path) in str(info.value) and field in str(info.value)


def test_a_world_with_broken_toml_names_the_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "[[patches]\nx = [0, 1]\n")
    with pytest.raises(ConfigError, match="not valid TOML") as info:
        load_world(path)
    assert info.value.file == str(path)


def test_an_unknown_world_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError) as info:
        load_world("no-such-world")
    assert "flat" in str(info.value) and "terrain-course" in str(info.value)


def test_a_user_world_file_is_walked(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        'name = "mine"\n[[patches]]\nterrain = "vegetated"\nx = [-1, 2]\nfriction = 0.7\n'
        "[[objects]]\ncenter = [1.0, 0.5, 0.05]\nsize = [0.1, 0.1, 0.1]\n",
    )
    sim = SimDriver(path)
    sim.open()
    sim.start()
    assert sim.world.name == "mine" and sim.world.material(sim.world.patches[0]).friction == 0.7
    assert sim.world.terrain_at(1.0, 0.5) == "hard" and sim.world.terrain_at(0.0, 0.0) == "vegetated"


def test_the_sim_config_is_strict() -> None:
    with pytest.raises(ValueError):
        SimConfig.model_validate({"servo": {"stall_torque": 2.9}})
    with pytest.raises(ValueError, match="divide"):
        SimConfig.model_validate({"substeps": 20, "electrical": {"samples_per_step": 3}})


def test_the_sim_config_imports_without_mujoco() -> None:
    import subprocess
    import sys

    code = "import sys\nfrom amosctl.drivers.sim.config import SimConfig\nprint('mujoco' in sys.modules)\n"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


def test_the_rough_heightfield_has_the_class_relief_around_the_patch_height() -> None:
    import mujoco

    sim = SimDriver("rough")
    sim.open()
    sim.start()
    patch = sim.world.patches[0]
    relief = sim.world.material(patch).relief_m
    heights = []
    geomid = np.zeros(1, np.int32)
    for x in np.linspace(-0.5, 1.5, 41):
        for y in np.linspace(-0.5, 0.5, 21):
            dist = mujoco.mj_ray(
                sim.m, sim.d, np.array([x, y, 1.0]), np.array([0, 0, -1.0]),
                np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, geomid,
            )  # fmt: skip
            heights.append(1.0 - dist)
    heights = np.array(heights)
    assert relief == pytest.approx(0.02)
    assert 0.6 * relief < np.ptp(heights) <= relief + 1e-9
    assert abs(np.mean(heights) - patch.top_z) < 0.003


@pytest.mark.parametrize(("world", "friction"), [("flat", 0.8), ("vegetated", 0.5)])
def test_feet_feel_the_friction_of_the_patch_they_stand_on(world: str, friction: float) -> None:
    sim = SimDriver(world)
    sim.open()
    sim.start()
    feet = {sim.m.geom(f"{leg}_foot_geom").id for leg in ("R1", "R2", "R3", "L1", "L2", "L3")}
    seen = [
        float(sim.d.contact.friction[i][0])
        for i in range(sim.d.ncon)
        if sim.d.contact.geom1[i] in feet or sim.d.contact.geom2[i] in feet
    ]
    assert len(seen) >= 6
    assert all(f == pytest.approx(friction) for f in seen)


def test_on_loose_ground_the_granular_medium_carries_the_feet_not_a_rigid_contact() -> None:
    sim = SimDriver("loose")
    sim.open()
    sim.start()
    feet = {sim.m.geom(f"{leg}_foot_geom").id for leg in ("R1", "R2", "R3", "L1", "L2", "L3")}
    rigid = [i for i in range(sim.d.ncon) if sim.d.contact.geom1[i] in feet or sim.d.contact.geom2[i] in feet]
    assert rigid == []
    assert sim.ground is not None and sim.ground.foot_force_n.sum() > 20  # most of the 66 N weight
    assert np.all(sim.read().foot_contact > 0.5)


def test_terrain_textures_are_deterministic_and_distinct() -> None:
    from amosctl.drivers.sim.textures import TEXTURE_SIZE, terrain_texture

    images = {
        c: np.frombuffer(terrain_texture(c, 0), np.uint8) for c in ("hard", "loose", "rough", "vegetated")
    }
    for img in images.values():
        assert img.size == TEXTURE_SIZE * TEXTURE_SIZE * 3 and img.std() > 5
    terrain_texture.cache_clear()
    assert np.array_equal(np.frombuffer(terrain_texture("loose", 0), np.uint8), images["loose"])
    assert not np.array_equal(np.frombuffer(terrain_texture("loose", 1), np.uint8), images["loose"])
    means = {c: img.reshape(-1, 3).mean(axis=0) for c, img in images.items()}
    assert means["vegetated"][1] > means["vegetated"][0]  # grass is green
