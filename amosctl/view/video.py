"""An MP4 of a logged walk, drawn from the link poses the log holds (docs/logging.md#video).

The log's ``foxglove.SceneUpdate`` (the body's and the world's shapes, once) becomes a MuJoCo model with
one mocap body per link frame; each ``foxglove.FrameTransforms`` message (the link poses of one step)
places those bodies. So the video needs nothing but the log: not the profile, not the world file, not the
code that built the simulator (which may have changed since the run). A log without a scene (an MBoard
run, a format 1 log) is refused with the reason.

Rendering is offscreen on the CPU, EGL first and OSMesa as the fallback, the way the terrain camera does
it (amosctl/drivers/sim/camera.py); the camera follows the trunk. OpenCV encodes ``mp4v``. The overlay
shows the run's time, the MI and gait in force, and the reflex onsets of the last second.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from amosctl.errors import AmosError, ConfigError
from amosctl.outputs import OutputKind, write_output
from amosctl.runtime.log import LogReader, RecordedEvent, open_log

VIDEO_TAG = b"amosctl-video/1"
"""Written in a top-level MP4 ``free`` box at the end of every video amosctl makes (players skip
``free`` boxes), so the output guard knows an amosctl video it may replace."""


def _is_amosctl_video(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 64))
            return VIDEO_TAG in f.read()
    except OSError:
        return False


VIDEO = OutputKind("an amosctl video", _is_amosctl_video)
"""The output kind of a video (amosctl/outputs.py checks and writes it)."""

REFLEX_KINDS = ("searching_onset", "elevation_onset")
"""Events the overlay lists for a second after they happen."""


@dataclass(frozen=True, slots=True)
class VideoOptions:
    """What the video looks like."""

    width: int = 640
    height: int = 480
    fps: float | None = None
    """Frames per second; None: the rate of the logged link transforms (real time, one frame each)."""
    distance_m: float = 1.4
    """Camera distance from the trunk."""
    elevation_deg: float = -25.0
    azimuth_deg: float = 135.0
    """Seen from behind and to the right at the start (0 = looking along +x)."""
    overlay: bool = True

    def check(self) -> None:
        """Raises ConfigError (exit 2) for a size, rate or distance out of range."""
        if not (16 <= self.width <= 3840 and 16 <= self.height <= 2160):
            raise ConfigError(f"video size {self.width}x{self.height} out of range 16x16 .. 3840x2160")
        if self.width % 2 or self.height % 2:
            raise ConfigError(f"video size {self.width}x{self.height} must be even (MPEG-4)")
        if self.fps is not None and not (0.5 <= self.fps <= 120):
            raise ConfigError(f"video fps {self.fps} out of range 0.5 .. 120")
        if not (0.2 <= self.distance_m <= 50):
            raise ConfigError(f"camera distance {self.distance_m} m out of range 0.2 .. 50")


@dataclass(frozen=True, slots=True)
class VideoResult:
    """What was written and how fast."""

    path: Path
    frames: int
    fps: float
    duration_s: float
    """Video length (s), the logged time it covers."""
    render_s: float
    """Wall time spent rendering and encoding."""

    @property
    def speed(self) -> float:
        """Logged seconds rendered per wall second (>= 1: faster than real time)."""
        return self.duration_s / self.render_s if self.render_s > 0 else math.inf

    def as_dict(self) -> dict[str, Any]:
        return {
            "video": str(self.path),
            "frames": self.frames,
            "fps": round(self.fps, 3),
            "duration_s": round(self.duration_s, 3),
            "render_s": round(self.render_s, 3),
            "speed_x_realtime": round(self.speed, 2),
        }


# ------------------------------------------------------------------------------- model from the scene


def _f(v: float) -> str:
    return repr(float(v))


def _v(obj: dict[str, Any], keys: str) -> str:
    return " ".join(_f(obj[k]) for k in keys)


def _pose_attrs(pose: dict[str, Any]) -> str:
    q = pose["orientation"]
    quat = f"{_f(q['w'])} {_f(q['x'])} {_f(q['y'])} {_f(q['z'])}"
    return f'pos="{_v(pose["position"], "xyz")}" quat="{quat}"'


def _rgba(color: dict[str, Any]) -> str:
    return _v(color, "rgba")


def _geoms(entity: dict[str, Any], meshes: list[str]) -> list[str]:
    out = []
    for c in entity.get("cubes", []):
        s = c["size"]
        size = " ".join(_f(max(s[k], 1e-4) / 2) for k in "xyz")
        out.append(f'<geom type="box" size="{size}" {_pose_attrs(c["pose"])} rgba="{_rgba(c["color"])}"/>')
    for c in entity.get("spheres", []):
        s = c["size"]
        if abs(s["x"] - s["y"]) < 1e-9 and abs(s["x"] - s["z"]) < 1e-9:
            kind, size = "sphere", _f(s["x"] / 2)
        else:
            kind, size = "ellipsoid", " ".join(_f(s[k] / 2) for k in "xyz")
        out.append(f'<geom type="{kind}" size="{size}" {_pose_attrs(c["pose"])} rgba="{_rgba(c["color"])}"/>')
    for c in entity.get("cylinders", []):
        s = c["size"]
        size = f"{_f(s['x'] / 2)} {_f(max(s['z'], 1e-4) / 2)}"
        out.append(
            f'<geom type="cylinder" size="{size}" {_pose_attrs(c["pose"])} rgba="{_rgba(c["color"])}"/>'
        )
    for c in entity.get("triangles", []):
        name = f"mesh{len(meshes)}"
        verts = " ".join(_v(p, "xyz") for p in c["points"])
        faces = " ".join(str(int(i)) for i in c["indices"])
        if not verts or not faces:
            continue
        meshes.append(f'<mesh name="{name}" vertex="{verts}" face="{faces}" inertia="shell"/>')
        out.append(f'<geom type="mesh" mesh="{name}" {_pose_attrs(c["pose"])} rgba="{_rgba(c["color"])}"/>')
    return out


def scene_model_xml(scene: dict[str, Any]) -> tuple[str, list[str]]:
    """MJCF of the logged scene: world shapes in the world body, each link's shapes on a mocap body named
    after its frame; and those frame names in mocap order."""
    meshes: list[str] = []
    world: list[str] = []
    bodies: list[str] = []
    frames: list[str] = []
    for entity in scene["entities"]:
        geoms = _geoms(entity, meshes)
        frame = entity["frame_id"]
        if frame == "world":
            world += geoms
        elif geoms:
            frames.append(frame)
            inner = "".join(geoms)
            bodies.append(f'<body name="{_xml_name(frame)}" mocap="true">{inner}</body>')
    xml = (
        '<mujoco model="amosctl-video"><compiler angle="radian"/>'
        '<visual><global offwidth="3840" offheight="2160"/><quality shadowsize="0" offsamples="0"/>'
        '<headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/></visual>'
        '<default><geom contype="0" conaffinity="0" group="0"/></default>'
        f"<asset>{''.join(meshes)}</asset>"
        '<worldbody><light directional="true" dir="-0.3 0.3 -1" diffuse="0.5 0.5 0.5"/>'
        f"{''.join(world)}{''.join(bodies)}</worldbody></mujoco>"
    )
    return xml, frames


def _xml_name(frame: str) -> str:
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in frame)


# ------------------------------------------------------------------------------- poses and overlay


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    u, w = q[:3], q[3]
    c = np.cross(u, v)
    return v + 2 * (w * c + np.cross(u, c))


def world_poses(
    children: Sequence[str], parents: Sequence[str], translation: np.ndarray, rotation: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each frame's world (position, x-y-z-w quaternion), composed down the tree (parents come first)."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {"world": (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))}
    for child, parent, t, q in zip(children, parents, translation, rotation, strict=True):
        if parent not in out:
            continue  # a frame whose parent is not in the tree: not drawn
        ppos, pq = out[parent]
        out[child] = (ppos + _rotate(pq, t), _quat_mul(pq, q / (np.linalg.norm(q) or 1.0)))
    return out


@dataclass(slots=True)
class _Overlay:
    """The text drawn on each frame, from the log's events."""

    events: list[RecordedEvent]
    mi: float | None = None
    gait: str = ""
    _next: int = 0

    def lines(self, t: float) -> list[str]:
        while self._next < len(self.events) and self.events[self._next].t <= t:
            e = self.events[self._next]
            self._next += 1
            if e.kind in ("gait_switch", "drive"):
                mi = e.data.get("mi_to", e.data.get("mi"))
                gait = e.data.get("to") if e.kind == "gait_switch" else e.data.get("gait")
                self.mi = float(mi) if isinstance(mi, int | float) else self.mi
                self.gait = str(gait) if isinstance(gait, str) else self.gait
        out = [f"t = {t:6.2f} s"]
        if self.mi is not None or self.gait:
            mi = "-" if self.mi is None else f"{self.mi:.3f}"
            out.append(f"MI {mi}  {self.gait.replace('_', ' ')}")
        recent = [
            f"{e.kind.removesuffix('_onset')} {e.data.get('leg', '')}".strip()
            for e in self.events[: self._next]
            if e.kind in REFLEX_KINDS and t - e.t <= 1.0
        ]
        if recent:
            out.append("reflex: " + ", ".join(recent[-4:]))
        return out


def _draw_text(frame: np.ndarray, lines: list[str]) -> None:
    import cv2

    scale = max(frame.shape[0] / 480, 0.5) * 0.55
    y = int(22 * scale / 0.55)
    for line in lines:
        for color, thick in (((0, 0, 0), 3), ((255, 255, 255), 1)):
            cv2.putText(frame, line, (10, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, thick, cv2.LINE_AA)
        y += int(24 * scale / 0.55)


# ------------------------------------------------------------------------------- rendering


def _gl_context(width: int, height: int) -> object:
    """A current offscreen GL context: EGL, else OSMesa (``MUJOCO_GL`` may force one), as the terrain
    camera opens it (amosctl/drivers/sim/camera.py)."""
    forced = os.environ.get("MUJOCO_GL", "").lower().strip()
    order = [forced] if forced in ("egl", "osmesa") else ["egl", "osmesa"]
    errors = []
    for backend in order:
        try:
            if backend == "osmesa" and os.environ.get("PYOPENGL_PLATFORM", "osmesa") != "osmesa":
                for mod in [m for m in sys.modules if m == "OpenGL" or m.startswith("OpenGL.")]:
                    del sys.modules[mod]
                os.environ["PYOPENGL_PLATFORM"] = "osmesa"
            if backend == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext  # type: ignore[no-redef]
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx
        except Exception as exc:  # noqa: BLE001 - any backend failure means: try the next one
            errors.append(f"{backend}: {exc}")
    raise AmosError(
        "cannot render the video: no offscreen GL context ("
        + "; ".join(errors)
        + "). Install Mesa (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6)."
    )


def _frame_times(times: Sequence[float], fps: float) -> Iterator[int]:
    """For each video frame k (at k / fps from the first pose), the index of the latest pose by then."""
    if not times:
        return
    i = 0
    k = 0
    t0 = times[0]
    while True:
        t = t0 + k / fps
        if t > times[-1] + 1e-9:
            return
        while i + 1 < len(times) and times[i + 1] <= t + 1e-9:
            i += 1
        yield i
        k += 1


def render_log_video(
    log: str | Path,
    out: str | Path,
    options: VideoOptions | None = None,
    *,
    force: bool = False,
    option: str | None = "--output",
    on_frame: Callable[[int], None] | None = None,
) -> VideoResult:
    """Render ``log``'s walk into an MP4 at ``out`` (see the module docstring). Raises ConfigError (exit 2)
    for a log with no body geometry or bad options, AmosError for a log that cannot be read or a video
    that cannot be written."""
    import cv2
    import mujoco

    opts = options or VideoOptions()
    opts.check()
    reader: LogReader = open_log(log)
    scene = reader.scene()
    if scene is None:
        raise ConfigError(
            f"{log}: the log has no body geometry (/amos/scene) to draw; only simulator runs logged in "
            f"format 2 carry it (this log: driver {reader.run.get('driver', '?')!r}, format {reader.format})"
        )
    poses = list(reader.link_poses())
    if not poses:
        raise ConfigError(f"{log}: the log has a scene but no link poses (/amos/body/tf) to animate it")
    from amosctl.outputs import check_output

    target = check_output(out, VIDEO, force=force, others=[log], option=option)
    xml, frames = scene_model_xml(scene)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except Exception as exc:  # noqa: BLE001 - MuJoCo reports compile errors as plain exceptions
        raise AmosError(f"{log}: the logged scene does not make a model: {exc}") from None
    data = mujoco.MjData(model)
    mocap = {f: int(model.body_mocapid[model.body(_xml_name(f)).id]) for f in frames}
    times = [p.t for p in poses]
    rate = opts.fps or (1 / float(np.median(np.diff(times))) if len(times) > 1 else 10.0)

    started = time.perf_counter()
    ctx = _gl_context(opts.width, opts.height)
    con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
    scn = mujoco.MjvScene(model, maxgeom=2000)
    scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    opt = mujoco.MjvOption()
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = opts.distance_m, opts.elevation_deg, opts.azimuth_deg
    rect = mujoco.MjrRect(0, 0, opts.width, opts.height)
    rgb = np.zeros((opts.height, opts.width, 3), np.uint8)
    overlay = _Overlay(sorted(reader.events(), key=lambda e: e.t))
    trunk = poses[0].children[0] if poses[0].children else None
    n = 0
    with tempfile.TemporaryDirectory(prefix="amosctl-video-") as tmp:
        tmp_mp4 = Path(tmp) / "video.mp4"
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")
        writer = cv2.VideoWriter(str(tmp_mp4), fourcc, rate, (opts.width, opts.height))
        if not writer.isOpened():
            raise AmosError("OpenCV cannot write MP4 (mp4v) video here")
        try:
            last = -1
            for i in _frame_times(times, rate):
                if i != last:
                    p = poses[i]
                    world = world_poses(p.children, p.parents, p.translation, p.rotation)
                    for frame, mid in mocap.items():
                        if frame in world:
                            pos, q = world[frame]
                            data.mocap_pos[mid] = pos
                            data.mocap_quat[mid] = (q[3], q[0], q[1], q[2])
                    mujoco.mj_kinematics(model, data)
                    if trunk in world:
                        cam.lookat[:] = world[trunk][0]
                    last = i
                ctx.make_current()  # type: ignore[attr-defined]
                mujoco.mjv_updateScene(model, data, opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
                mujoco.mjr_render(rect, scn, con)
                mujoco.mjr_readPixels(rgb, None, rect, con)
                image = cv2.cvtColor(np.flipud(rgb), cv2.COLOR_RGB2BGR)
                if opts.overlay:
                    _draw_text(image, overlay.lines(times[0] + n / rate))
                writer.write(image)
                n += 1
                if on_frame is not None:
                    on_frame(n)
        finally:
            writer.release()
            ctx.free()  # type: ignore[attr-defined]
        video = tmp_mp4.read_bytes()
    free_box = (8 + len(VIDEO_TAG)).to_bytes(4, "big") + b"free" + VIDEO_TAG
    write_output(target, video + free_box, VIDEO, force=force, option=option, others=[log])
    elapsed = time.perf_counter() - started
    return VideoResult(path=target, frames=n, fps=rate, duration_s=n / rate, render_s=elapsed)
