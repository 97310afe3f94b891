"""Exteroceptive sensors, determinism and the camera."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gl_helpers import GL_LIBRARIES, require_gl

from amosctl.drivers.sim import SimConfig, SimDriver, TripodPattern, World
from amosctl.drivers.sim.body import NAMES, US_SITES
from amosctl.robot import MotorCommand


def _started(world: str | World = "flat", **kw: object) -> SimDriver:
    sim = SimDriver(world, **kw)
    sim.open()
    sim.start()
    return sim


def test_ultrasonic_range_falls_as_the_robot_approaches_a_wall() -> None:
    sim = _started("walls")
    pattern = TripodPattern()
    wall = next(o for o in sim.world.objects if o.name == "wall_inner")
    wall_face = wall.center[0] - wall.size[0] / 2
    site = sim.m.site(US_SITES[0]).id
    samples = []
    rng = sim.config.sensors.us_range_m
    for k in range(int(5.0 / sim.step_s)):
        reading = sim.read()
        gap = wall_face - sim.d.site_xpos[site][0]
        samples.append((gap, reading.ultrasonic[0], reading.ultrasonic[1]))
        if gap < 0.06:
            break
        sim.write(MotorCommand(pattern.command(k * sim.step_s, sim.config.stand)))
    gaps, right, left = (np.array(c) for c in zip(*samples, strict=True))
    assert gaps[0] > rng + 0.1 and gaps[-1] < 0.1  # it walked from out of range to the wall
    far = gaps > rng + 0.05
    assert np.all(right[far] == 0) and np.all(left[far] == 0)
    near = gaps < 0.25
    # the nearest ray cannot be closer than the perpendicular gap, nor much farther than the cone edge
    slack = 0.02
    assert np.all(right <= np.clip((rng - gaps) / rng, 0, 1) + slack)
    cone = math.radians(sim.config.sensors.us_yaw_deg + sim.config.sensors.us_cone_half_angle_deg)
    assert np.all(right[near] >= (rng - gaps[near] / math.cos(cone)) / rng - 0.05)
    # and it rises as the gap shrinks
    assert np.corrcoef(gaps[gaps < rng], right[gaps < rng])[0, 1] < -0.95
    assert np.corrcoef(gaps[gaps < rng], left[gaps < rng])[0, 1] < -0.95


def test_ultrasonic_and_ir_read_nothing_on_an_open_floor() -> None:
    sim = _started("flat")
    pattern = TripodPattern()
    for k in range(int(3.0 / sim.step_s)):
        reading = sim.read()
        assert np.all(reading.ultrasonic == 0) and np.all(reading.ir == 0)
        sim.write(MotorCommand(pattern.command(k * sim.step_s, sim.config.stand)))


def test_tibia_ir_sees_the_step_face() -> None:
    sim = _started("step-11cm")
    pattern = TripodPattern()
    peak = np.zeros(6)
    for k in range(int(4.0 / sim.step_s)):
        peak = np.maximum(peak, sim.read().ir)
        sim.write(MotorCommand(pattern.command(k * sim.step_s, sim.config.stand)))
    # the front legs (R1, L1) run into the step face at x = 0.6 m; the hind legs never get there
    assert peak[0] > 0.3 and peak[3] > 0.3
    assert peak[2] == 0 and peak[5] == 0


def test_light_sensors_see_the_lamp_on_the_left() -> None:
    sim = _started("light-source")
    light = sim.read().light
    lamp = np.array(sim.world.lights[0].position)
    assert lamp[1] > 0  # the lamp is on the left of the start heading
    assert np.all(light > 0) and light[0] > light[2]  # (left, middle, right)
    # the middle sensor follows 1 - exp(-I cos / d^2 / reference)
    origin = sim.d.site_xpos[sim.m.site("light_middle").id]
    to = lamp - origin
    dist = np.linalg.norm(to)
    normal = sim.d.xmat[sim.m.body(NAMES.front).id].reshape(3, 3)[:, 0]
    expected = 1 - math.exp(-sim.world.lights[0].intensity * (normal @ to / dist) / dist**2)
    assert light[1] == pytest.approx(expected, rel=1e-6)
    assert np.all(_started("flat").read().light == 0)


def test_inclinometer_matches_the_trunk_attitude() -> None:
    sim = _started("flat")
    sim.d.qpos[3:7] = [math.cos(math.radians(5)), math.sin(math.radians(5)), 0, 0]  # roll +10 deg about x
    import mujoco

    mujoco.mj_forward(sim.m, sim.d)
    sim._reading = None
    roll, pitch = sim.read().inclinometer_deg
    assert roll == pytest.approx(10.0, abs=1e-6)  # + = right side down
    assert pitch == pytest.approx(0.0, abs=1e-6)
    sim.d.qpos[3:7] = [math.cos(math.radians(6)), 0, math.sin(math.radians(6)), 0]  # +12 deg about y
    mujoco.mj_forward(sim.m, sim.d)
    sim._reading = None
    roll, pitch = sim.read().inclinometer_deg
    assert pitch == pytest.approx(-12.0, abs=1e-6)  # rotating about +y (left axis) puts the nose down
    assert roll == pytest.approx(0.0, abs=1e-6)


def _stream(world: str, seed: int, noise: float) -> np.ndarray:
    cfg = SimConfig(sensors={"noise_std": noise})
    sim = _started(world, config=cfg, seed=seed)
    pattern = TripodPattern()
    rows = []
    for k in range(int(2.0 / sim.step_s)):
        r = sim.read()
        rows.append(np.concatenate([r.foot_contact, r.ultrasonic, r.ir, [r.current_a], r.inclinometer_deg,
                                    r.light, r.joint_angles, sim.d.qpos]))  # fmt: skip
        sim.write(MotorCommand(pattern.command(k * sim.step_s, sim.config.stand)))
    return np.array(rows)


def test_identical_runs_give_identical_sensor_streams() -> None:
    a = _stream("rough", seed=3, noise=0.01)
    b = _stream("rough", seed=3, noise=0.01)
    assert np.array_equal(a, b)  # bit-identical
    c = _stream("rough", seed=4, noise=0.01)
    assert not np.array_equal(a, c)  # the seed matters (noise and gravel)


@pytest.mark.slow
def test_separate_processes_give_identical_trajectories() -> None:
    import subprocess
    import sys

    code = (
        "import hashlib, numpy as np\n"
        "from amosctl.drivers.sim import SimDriver, TripodPattern\n"
        "from amosctl.robot import MotorCommand\n"
        "s = SimDriver('rough'); s.open(); s.start(); p = TripodPattern(); h = hashlib.sha256()\n"
        "for k in range(40):\n"
        "    r = s.read(); h.update(r.foot_contact.tobytes()); h.update(r.joint_angles.tobytes())\n"
        "    s.write(MotorCommand(p.command(k * s.step_s, s.config.stand))); h.update(s.d.qpos.tobytes())\n"
        "print(h.hexdigest())\n"
    )
    digests = {
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    }
    assert len(digests) == 1 and len(digests.pop().strip()) == 64


def test_restarting_a_driver_repeats_the_run() -> None:
    sim = _started("flat")
    pattern = TripodPattern()

    def run() -> np.ndarray:
        sim.start()
        for k in range(30):
            sim.write(MotorCommand(pattern.command(k * sim.step_s, sim.config.stand)))
        return sim.d.qpos.copy()

    assert np.array_equal(run(), run())


@pytest.mark.gl
def test_camera_produces_a_textured_frame_of_the_configured_size() -> None:
    cfg = SimConfig(camera={"width": 96, "height": 72, "period_steps": 2})
    sim = _started("terrain-course", config=cfg, camera=True)
    try:
        frames = []
        for _ in range(4):
            frames.append(sim.read().camera)
            sim.write(MotorCommand(sim.config.stand.motor_values()))
        assert frames[1] is None and frames[3] is None  # every 2nd step only
        frame = frames[0]
        assert frame is not None and frame.pixels.shape == (72, 96, 3) and frame.pixels.dtype == np.uint8
        assert frame.pixels.std() > 5  # not blank: the texture shows
        assert sim.terrain_under_camera() == "loose"
        assert frames[2].t == pytest.approx(2 * sim.step_s)
    finally:
        sim.close()
    sim.close()  # idempotent


@pytest.mark.gl
def test_camera_sees_different_terrains_differently() -> None:
    means = {}
    for world in ("flat", "vegetated"):
        sim = _started(world, camera=True)
        try:
            means[world] = sim.capture_frame().pixels.reshape(-1, 3).mean(axis=0)
        finally:
            sim.close()
    # grass is green-dominant, the floor is not
    assert means["vegetated"][1] > means["vegetated"][0] and means["flat"][0] > means["flat"][1]


@pytest.mark.parametrize("backend", sorted(GL_LIBRARIES))
def test_each_gl_backend_renders_a_real_frame(backend: str) -> None:
    """In a fresh process (a GL platform cannot be switched once loaded). CI installs Mesa's EGL and OSMesa
    (libegl-mesa0, libosmesa6, see .ci/run), so both backends must deliver a non-blank frame of the default
    size ("auto" would hide a broken EGL behind the OSMesa fallback). Where a backend's library is absent
    the test says so and is skipped (outside CI)."""
    require_gl(backend)
    import io
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import numpy as np\n"
        "from amosctl.drivers.sim import SimConfig, SimDriver\n"
        f"sim = SimDriver('flat', config=SimConfig(camera={{'backend': {backend!r}}}), camera=True)\n"
        "sim.open(); sim.start()\n"
        "f = sim.capture_frame()\n"
        "np.save(sys.stdout.buffer, f.pixels)\n"
        "sim.close()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr.decode(errors="replace")
    pixels = np.load(io.BytesIO(done.stdout))
    assert pixels.shape == (120, 160, 3) and pixels.dtype == np.uint8
    assert pixels.std() > 5  # not blank: floor texture and horizon show
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50


@pytest.mark.parametrize("world", ["flat", "loose"])
def test_ultrasonic_ignores_the_floor_at_grazing_incidence(world: str) -> None:
    """The controller's low posture (CTr 60, FTi -125, BJ -2.25 deg: belly on the ground) puts the lower
    rays of both cones onto the floor ~0.3 m ahead; the floor, seen at grazing incidence, returns no echo.
    (On rough ground a stone's flank facing the sensor can echo, as a real stone would.)"""
    low = {"ctr_deg": 60.0, "fti_deg": -125.0, "bj_deg": -2.25}
    echo_all = SimConfig.model_validate({"stand": low, "sensors": {"us_max_incidence_deg": 90.0}})
    blind = _started(world, config=echo_all)
    assert blind.read().ultrasonic.max() > 0.1  # without the incidence limit the floor is "seen"
    sim = _started(world, config=SimConfig.model_validate({"stand": low}))
    assert sim.d.xpos[sim.m.body(NAMES.front).id][2] < 0.05  # the front really is low
    assert np.all(sim.read().ultrasonic == 0)


def test_ultrasonic_echo_needs_near_normal_incidence() -> None:
    """A wall met head-on echoes; a wall alongside the path, which the outer rays of the right cone meet at
    66..90 deg from its normal, echoes only when the incidence limit is lifted."""

    def world(center: list[float], size: list[float]) -> World:
        return World.model_validate(
            {"patches": [{"x": [-1, 1.5], "y": [-1, 1]}], "objects": [{"center": center, "size": size}]}
        )

    head_on = _started(world([0.45, 0, 0.15], [0.02, 0.6, 0.3])).read().ultrasonic
    alongside = world([0.7, -0.13, 0.15], [0.8, 0.02, 0.3])
    limit = SimConfig().sensors.us_max_incidence_deg
    assert 90.0 - limit > 24.0  # the steepest ray (14 + 10 deg yaw) meets the side wall beyond the limit
    grazing = _started(alongside).read().ultrasonic
    unlimited = _started(
        alongside, config=SimConfig.model_validate({"sensors": {"us_max_incidence_deg": 90}})
    )
    assert np.all(head_on > 0.1)
    assert grazing[0] == 0 and unlimited.read().ultrasonic[0] > 0
