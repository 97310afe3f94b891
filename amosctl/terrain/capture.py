"""Recording labelled terrain frames from a simulated body (the logic of ``amosctl terrain-capture``).

This module knows no driver: it plans sessions (random start, viewpoint, lamps and exposure drawn from a
:class:`~amosctl.terrain.config.CaptureConfig`) and records frames from any *body* that can walk, render
its camera and name the terrain it looks at (:class:`CaptureBody`). The command builds the simulator
for each plan and hands it in, so ``terrain/`` never imports ``drivers/``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from amosctl.robot import CameraFrame, MotorCommand
from amosctl.terrain.config import CaptureConfig


class CaptureBody(Protocol):
    """What a session needs from the simulator (``SimDriver`` has all of it)."""

    def write(self, command: MotorCommand) -> None: ...
    def capture_frame(self) -> CameraFrame: ...
    def terrain_under_camera(self) -> str | None: ...
    def ground_truth(self) -> object: ...


@dataclass(frozen=True, slots=True)
class PatchArea:
    """A rectangle of one terrain class in one world, where a session may start."""

    world: str
    terrain: str
    x: tuple[float, float]
    y: tuple[float, float]


@dataclass(frozen=True, slots=True)
class SessionPlan:
    """Everything random about one session; recorded next to the frames so a data set can be rebuilt."""

    index: int
    world: str
    terrain: str
    """The class of the patch the session starts on (frames are labelled by what the camera sees)."""
    start_x: float
    start_y: float
    start_yaw_deg: float
    pitch_down_deg: float
    fovy_deg: float
    lamps: list[tuple[float, float, float]]
    exposure_gain: float
    exposure_gamma: float
    white_balance: tuple[float, float, float]
    seed: int
    walk_fits: bool
    """False when the patch was too small for the expected walk and the session starts at its centre."""

    @property
    def name(self) -> str:
        return f"{self.world}-s{self.index:03d}"


def plan_session(
    index: int,
    area: PatchArea,
    cfg: CaptureConfig,
    rng: np.random.Generator,
    step_s: float,
    ground_z: float = 0.0,
) -> SessionPlan:
    """Draw one session's start, viewpoint, lamps and exposure (see :class:`CaptureConfig`).

    The heading is random; the start is drawn so that the expected walk (``expected_speed_m_s`` over a
    session's steps) stays ``edge_margin_m`` inside the patch, so the camera does not look over its edge
    and the robot does not step off it. If no start fits after a few headings, the patch centre is used.
    """
    m = cfg.edge_margin_m
    path = cfg.expected_speed_m_s * (cfg.settle_steps + cfg.frames_per_session * cfg.every_steps) * step_s
    (x0, x1), (y0, y1) = area.x, area.y
    x, y, yaw = (x0 + x1) / 2, (y0 + y1) / 2, float(rng.uniform(-180.0, 180.0))
    fits = False
    for _ in range(20):
        heading = float(rng.uniform(-180.0, 180.0))
        dx, dy = path * math.cos(math.radians(heading)), path * math.sin(math.radians(heading))
        lo_x, hi_x = x0 + m + max(0.0, -dx), x1 - m - max(0.0, dx)
        lo_y, hi_y = y0 + m + max(0.0, -dy), y1 - m - max(0.0, dy)
        if lo_x < hi_x and lo_y < hi_y:
            x, y, yaw = float(rng.uniform(lo_x, hi_x)), float(rng.uniform(lo_y, hi_y)), heading
            fits = True
            break
    n_lamps = int(rng.integers(cfg.lamps[0], cfg.lamps[1] + 1))
    lamps = []
    for _ in range(n_lamps):  # around the walk ahead, within about a metre
        ahead = float(rng.uniform(0.0, 1.0))
        side = float(rng.uniform(-0.6, 0.6))
        yr = math.radians(yaw)
        lx = x + ahead * math.cos(yr) - side * math.sin(yr)
        ly = y + ahead * math.sin(yr) + side * math.cos(yr)
        lamps.append((lx, ly, ground_z + float(rng.uniform(*cfg.lamp_height_m))))
    wb = tuple(float(v) for v in rng.uniform(1 - cfg.white_balance, 1 + cfg.white_balance, 3))
    return SessionPlan(
        index=index,
        world=area.world,
        terrain=area.terrain,
        start_x=x,
        start_y=y,
        start_yaw_deg=yaw,
        pitch_down_deg=float(rng.uniform(*cfg.pitch_down_deg)),
        fovy_deg=float(rng.uniform(*cfg.fovy_deg)),
        lamps=lamps,
        exposure_gain=float(rng.uniform(*cfg.exposure_gain)),
        exposure_gamma=float(rng.uniform(*cfg.exposure_gamma)),
        white_balance=wb,  # type: ignore[arg-type]
        seed=int(rng.integers(0, 2**31 - 1)),
        walk_fits=fits,
    )


def expose(pixels: np.ndarray, plan: SessionPlan, noise_std: float, rng: np.random.Generator) -> np.ndarray:
    """The camera's response: gamma, exposure gain, white balance and sensor noise on an RGB frame."""
    x = pixels.astype(np.float32) / 255.0
    x = np.power(x, plan.exposure_gamma) * plan.exposure_gain
    x = x * np.asarray(plan.white_balance, np.float32)[None, None, :]
    x = x * 255.0
    if noise_std > 0:
        x = x + rng.normal(0.0, noise_std, x.shape).astype(np.float32)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


@dataclass(slots=True)
class SessionResult:
    plan: SessionPlan
    frames: dict[str, int] = field(default_factory=dict)
    steps: int = 0
    fell: bool = False


def record_session(
    body: CaptureBody,
    walk: Callable[[float], np.ndarray],
    step_s: float,
    plan: SessionPlan,
    cfg: CaptureConfig,
    wanted: Callable[[str], bool],
    save: Callable[[str, int, np.ndarray], None],
    classes: Sequence[str],
) -> SessionResult:
    """Walk ``body`` with ``walk(t) -> 19 motor values`` and keep a frame every ``cfg.every_steps`` steps
    whose label (the class at the view centre) is one of ``classes`` and still ``wanted``.

    ``save(label, step, rgb)`` stores a kept frame. The session ends when it has kept
    ``cfg.frames_per_session`` frames, when the body fell, or after twice the steps that would need.
    """
    rng = np.random.default_rng(plan.seed)
    result = SessionResult(plan)
    kept = 0
    max_steps = cfg.settle_steps + 2 * cfg.frames_per_session * cfg.every_steps
    for step in range(1, max_steps + 1):
        body.write(MotorCommand(np.asarray(walk(step * step_s), dtype=float)))
        result.steps = step
        if getattr(body.ground_truth(), "fell", False):
            result.fell = True
            break
        if step < cfg.settle_steps or (step - cfg.settle_steps) % cfg.every_steps:
            continue
        label = body.terrain_under_camera()
        if label is None or label not in classes or not wanted(label):
            continue
        frame = body.capture_frame()
        save(label, step, expose(frame.pixels, plan, cfg.noise_std, rng))
        result.frames[label] = result.frames.get(label, 0) + 1
        kept += 1
        if kept >= cfg.frames_per_session:
            break
    return result
