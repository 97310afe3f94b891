"""Encoding one step's messages to JSON bytes fast, and decoding them back exactly.

The writer's budget is ~100 us for a whole step, so nothing here builds dicts or calls ``json.dumps``
per step: each channel has a ``%``-template built once from its field names, filled with the step's floats
by C-level ``%r`` formatting (``repr`` is the shortest string that reads back as the same float64).
Non-finite values take a slower path that writes ``null`` / ``1e999`` / ``-1e999`` (see
:mod:`amosctl.runtime.log.schemas`); whether a step needs it is one ``sum``: a sum of floats is finite
only if every term is.

Decoding checks shape and type of every field, because a log file may come from anywhere.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from amosctl.robot import LEG_NAMES, MOTOR_NAMES, N_MOTORS, MotorCommand, SensorReading
from amosctl.robot import SENSOR_ARRAYS as SENSOR_NAMES
from amosctl.runtime.log.schemas import (
    RESERVED_SNAPSHOT_KEYS,
    SCENE_PRIMITIVES,
    SENSOR_ARRAYS,
    SENSOR_PER_LEG,
)

_SLOT = "\x00"
"""Placeholder for one float while a template is built; replaced by ``%r`` or ``%s``."""
_INT = "\x01"
"""Placeholder for one integer (the step) while a template is built; replaced by ``%d``."""
_STAMP = "\x02"
"""Placeholder for a Foxglove ``{sec, nsec}`` time, filled in by ``str.replace`` after formatting (it
occurs many times in one message, between the numbers)."""

_NAN = float("nan")
_NUMBER_TYPES = (float, int)


class PayloadError(ValueError):
    """A message payload does not match its schema (the reader turns it into a LogError)."""


def number_token(x: float) -> str:
    """One float as a JSON number token: repr for finite values, null for NaN, +/-1e999 for infinities."""
    if math.isfinite(x):
        return repr(x)
    if math.isnan(x):
        return "null"
    return "1e999" if x > 0 else "-1e999"


class _Template:
    """A JSON text with numbered number slots, in a fast (``%r``) and a non-finite-safe (``%s``) form."""

    def __init__(self, text: str, decimals: int | None = None) -> None:
        self.n_values = text.count(_SLOT)
        escaped = text.replace("%", "%%").replace(_INT, "%d")
        self.fast = escaped.replace(_SLOT, "%r" if decimals is None else f"%.{decimals}f")
        self.safe = escaped.replace(_SLOT, "%s")

    def fill(self, head: tuple[int, ...], values: list[float]) -> bytes:
        """``head`` are integer fields (step), ``values`` the floats in slot order."""
        try:
            if math.isfinite(sum(values)):
                return (self.fast % (*head, *values)).encode()
            return (self.safe % (*head, *map(number_token, values))).encode()
        except TypeError:  # wrong number of values: an array of the wrong length
            raise ValueError(f"expected {self.n_values} numbers, got {len(values)}") from None


def _slots(n: int) -> str:
    return "[" + ",".join([_SLOT] * n) + "]"


def _named_slots(names: tuple[str, ...]) -> str:
    return "{" + ",".join(f'"{n}":{_SLOT}' for n in names) + "}"


def _sensor_layout(with_joints: bool) -> tuple[_Template, list[int]]:
    """The format 2 sensors template and, for each of its slots, the index of its value in
    :meth:`StepEncoder._sensor_values`' order (t, sensor_t, the arrays of SENSOR_ARRAYS with current_a
    after ir, then the joints)."""
    offsets: dict[str, int] = {}
    at = 2
    for name, n in SENSOR_ARRAYS:
        offsets[name] = at
        at += n
        if name == "ir":
            offsets["current_a"] = at
            at += 1
    order = [0, 1]
    parts = ['{"step":' + _INT + ',"t":', _SLOT, ',"sensor_t":', _SLOT]
    for leg_i, leg in enumerate(LEG_NAMES):
        parts.append(f',"{leg}":' + _named_slots(SENSOR_PER_LEG))
        order += [offsets[name] + leg_i for name in SENSOR_PER_LEG]
    for name in ("ultrasonic", "current_a", "inclinometer_deg", "light"):
        if name == "current_a":
            parts.append(',"current_a":' + _SLOT)
            order.append(offsets[name])
            continue
        names = SENSOR_NAMES[name]
        parts.append(f',"{name}":' + _named_slots(names))
        order += [offsets[name] + i for i in range(len(names))]
    if with_joints:
        parts.append(',"joint_angles":' + _named_slots(MOTOR_NAMES))
        order += [at + i for i in range(N_MOTORS)]
    parts.append("}")
    return _Template("".join(parts)), order


def check_snapshot_names(names: Sequence[str]) -> tuple[str, ...]:
    """The snapshot names as a tuple; raises ValueError for an empty, duplicate or reserved name."""
    out = tuple(names)
    for name in out:
        if not isinstance(name, str) or not name:
            raise ValueError(f"snapshot names must be non-empty strings, got {name!r}")
        if name in RESERVED_SNAPSHOT_KEYS:
            raise ValueError(f"snapshot name {name!r} is reserved in the controller message")
    if len(set(out)) != len(out):
        dupes = sorted({n for n in out if out.count(n) > 1})
        raise ValueError(f"duplicate snapshot names: {dupes}")
    return out


class StepEncoder:
    """Encodes (sensors, motors, snapshot) of one step into the three JSON payloads (format 2)."""

    def __init__(self, snapshot_names: Sequence[str]) -> None:
        self.snapshot_names = check_snapshot_names(snapshot_names)
        self._sensors, self._order = _sensor_layout(with_joints=False)
        self._sensors_joints, self._order_joints = _sensor_layout(with_joints=True)
        self._motors = _Template('{"step":' + _INT + "," + _named_slots(MOTOR_NAMES)[1:])
        keys = "".join(f",{json.dumps(name)}:{_SLOT}" for name in self.snapshot_names)
        self._controller = _Template('{"step":' + _INT + keys + "}")

    def sensors(self, step: int, t: float, s: SensorReading) -> bytes:
        values = [float(t), float(s.t)]
        values += s.foot_contact.tolist()
        values += s.ultrasonic.tolist()
        values += s.ir.tolist()
        values.append(float(s.current_a))
        values += s.inclinometer_deg.tolist()
        values += s.light.tolist()
        order = self._order
        template = self._sensors
        if s.joint_angles is not None:
            values += s.joint_angles.tolist()
            order, template = self._order_joints, self._sensors_joints
        if len(values) != len(order):  # an array of the wrong length
            raise ValueError(f"expected {len(order)} numbers, got {len(values)}")
        return template.fill((step,), [values[i] for i in order])

    def motors(self, step: int, command: MotorCommand) -> bytes:
        return self._motors.fill((step,), command.values.tolist())

    def controller(self, step: int, snapshot: np.ndarray) -> bytes:
        return self._controller.fill((step,), snapshot.tolist())


def stamp(ns: int) -> str:
    """A log time (ns since 1970) as Foxglove's JSON time ``{"sec": .., "nsec": ..}``."""
    sec, nsec = divmod(ns, 1_000_000_000)
    return f'{{"sec":{sec},"nsec":{nsec}}}'


_XYZ = '{"x":' + _SLOT + ',"y":' + _SLOT + ',"z":' + _SLOT + "}"
_XYZW = '{"x":' + _SLOT + ',"y":' + _SLOT + ',"z":' + _SLOT + ',"w":' + _SLOT + "}"


BODY_DECIMALS = 6
"""The body topics are for seeing the robot, not for replay: their numbers are written with 6 decimals
(micrometres, micro-radians, micro-newtons), which costs a fifth of the shortest round-trip ``repr`` of
each float (measured: 32 against 152 us for the 182 numbers of the link transforms)."""


class BodyEncoder:
    """Encodes the simulator's body topics (``/amos/body/*``) for one fixed list of link frames."""

    def __init__(self, frames: Sequence[str], parents: Sequence[str]) -> None:
        self.frames, self.parents = tuple(frames), tuple(parents)
        transforms = ",".join(
            f'{{"timestamp":{_STAMP},"parent_frame_id":{json.dumps(p)},"child_frame_id":{json.dumps(c)},'
            f'"translation":{_XYZ},"rotation":{_XYZW}}}'
            for c, p in zip(self.frames, self.parents, strict=True)
        )
        self._tf = _Template('{"transforms":[' + transforms + "]}", BODY_DECIMALS)
        self._pose = _Template(
            '{"timestamp":' + _STAMP + ',"frame_id":"world","pose":{"position":' + _XYZ
            + ',"orientation":' + _XYZW + "}}", BODY_DECIMALS
        )  # fmt: skip
        feet = "".join(
            f',"{leg}":{{"x":{_SLOT},"y":{_SLOT},"z":{_SLOT},"force_n":{_SLOT}}}' for leg in LEG_NAMES
        )
        self._feet = _Template('{"step":' + _INT + ',"t":' + _SLOT + feet + "}", BODY_DECIMALS)
        joints = '{"step":' + _INT + ',"t":' + _SLOT + "," + _named_slots(MOTOR_NAMES)[1:]
        self._joints = _Template(joints, BODY_DECIMALS)

    def tf(self, stamp_json: str, translation: np.ndarray, rotation: np.ndarray) -> bytes:
        values = np.concatenate((translation, rotation), axis=1).ravel().tolist()
        return self._tf.fill((), values).replace(_STAMP.encode(), stamp_json.encode())

    def pose(self, stamp_json: str, position: np.ndarray, orientation: np.ndarray) -> bytes:
        values = position.tolist() + orientation.tolist()
        return self._pose.fill((), values).replace(_STAMP.encode(), stamp_json.encode())

    def feet(self, step: int, t: float, position: np.ndarray, force_n: np.ndarray) -> bytes:
        values = np.concatenate((position, force_n[:, None]), axis=1).ravel().tolist()
        return self._feet.fill((step,), [float(t), *values])

    def joints(self, step: int, t: float, angles_rad: np.ndarray) -> bytes:
        return self._joints.fill((step,), [float(t), *angles_rad.tolist()])


def encode_json(obj: Any) -> str:
    """Free-form JSON (event data) with the same NaN/inf convention; keys are made strings."""
    if isinstance(obj, bool) or obj is None:
        return json.dumps(obj)
    if isinstance(obj, int | np.integer):
        return str(int(obj))
    if isinstance(obj, float | np.floating):
        return number_token(float(obj))
    if isinstance(obj, str):
        return json.dumps(obj)
    if isinstance(obj, dict):
        return "{" + ",".join(f"{json.dumps(str(k))}:{encode_json(v)}" for k, v in obj.items()) + "}"
    if isinstance(obj, list | tuple | np.ndarray):
        items = obj.tolist() if isinstance(obj, np.ndarray) else obj
        return "[" + ",".join(encode_json(v) for v in items) + "]"
    raise TypeError(f"cannot log a value of type {type(obj).__name__} in event data")


# ---------------------------------------------------------------- decoding


def loads(payload: bytes) -> dict[str, Any]:
    """Parse a JSON object; bad UTF-8, bad syntax, nesting bombs or a non-object raise PayloadError."""
    try:
        obj = json.loads(payload)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise PayloadError(f"not valid JSON ({type(exc).__name__}: {str(exc)[:80]})") from None
    if not isinstance(obj, dict):
        raise PayloadError(f"expected a JSON object, got {type(obj).__name__}")
    return obj


def _float(obj: dict[str, Any], key: str) -> float:
    v = obj.get(key, ...)
    if v is None:
        return _NAN
    if type(v) not in _NUMBER_TYPES:
        raise PayloadError(f"field {key!r} must be a number or null, got {v!r:.40}")
    return float(v)


def _floats(obj: dict[str, Any], key: str, n: int) -> np.ndarray:
    v = obj.get(key)
    if type(v) is not list or len(v) != n:
        raise PayloadError(f"field {key!r} must be a list of {n} numbers")
    for x in v:
        if x is not None and type(x) not in _NUMBER_TYPES:
            raise PayloadError(f"field {key!r} holds {x!r:.40}, not a number")
    return np.array(v, dtype=np.float64)  # None -> NaN


def _step(obj: dict[str, Any]) -> int:
    v = obj.get("step")
    if type(v) is not int or v < 0:
        raise PayloadError(f"field 'step' must be a non-negative integer, got {v!r:.40}")
    return v


def _named(obj: dict[str, Any], key: str, names: Sequence[str]) -> np.ndarray:
    """A format 2 object of numbers by name -> the array in ``names`` order."""
    v = obj.get(key)
    if type(v) is not dict:
        raise PayloadError(f"field {key!r} must be an object with keys {', '.join(names)}")
    return np.array([_float_required(v, name, key) for name in names], dtype=np.float64)


def _float_required(obj: dict[str, Any], name: str, parent: str) -> float:
    if name not in obj:
        raise PayloadError(f"field {parent!r} has no {name!r}")
    return _float(obj, name)


def decode_sensors(payload: bytes, version: str = "2") -> tuple[int, float, SensorReading]:
    """``/amos/sensors`` -> (step, log time, reading), in log format ``version`` (1 or 2)."""
    obj = loads(payload)
    joints = obj.get("joint_angles")
    if version == "1":
        arrays = {name: _floats(obj, name, n) for name, n in SENSOR_ARRAYS}
        angles = None if joints is None else _floats(obj, "joint_angles", N_MOTORS)
    else:
        per_leg = np.array([_named(obj, leg, SENSOR_PER_LEG) for leg in LEG_NAMES])
        arrays = {name: per_leg[:, i].copy() for i, name in enumerate(SENSOR_PER_LEG)}
        for name in ("ultrasonic", "inclinometer_deg", "light"):
            arrays[name] = _named(obj, name, SENSOR_NAMES[name])
        angles = None if joints is None else _named(obj, "joint_angles", MOTOR_NAMES)
    reading = SensorReading(
        t=_float(obj, "sensor_t"),
        current_a=_float(obj, "current_a"),
        joint_angles=angles,
        **arrays,
    )
    return _step(obj), _float(obj, "t"), reading


def decode_motors(payload: bytes, version: str = "2") -> tuple[int, MotorCommand]:
    """``/amos/motors`` -> (step, command), in log format ``version`` (1 or 2)."""
    obj = loads(payload)
    if version == "1":
        return _step(obj), MotorCommand(_floats(obj, "values", N_MOTORS))
    return _step(obj), MotorCommand(_named({"m": obj}, "m", MOTOR_NAMES))


def decode_controller(payload: bytes) -> tuple[int, dict[str, float]]:
    """``/amos/controller`` -> (step, snapshot name -> value, NaN for null)."""
    obj = loads(payload)
    step = _step(obj)
    del obj["step"]
    for k, v in obj.items():
        if v is None:
            obj[k] = _NAN
        elif type(v) not in _NUMBER_TYPES:
            raise PayloadError(f"snapshot signal {k!r} holds {v!r:.40}, not a number")
    return step, obj


# ---------------------------------------------------------------- the scene (once per log)


def _quat_rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """Vector ``v`` rotated by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q
    vx, vy, vz = v
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return vx + 2 * (w * cx + dx), vy + 2 * (w * cy + dy), vz + 2 * (w * cz + dz)


def _xyz(v: Sequence[float]) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _pose(position: Sequence[float], orientation: Sequence[float]) -> dict[str, Any]:
    q = orientation
    return {"position": _xyz(position), "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}}


def scene_update(stamp_json: str, shapes: Sequence[Any]) -> bytes:
    """A ``foxglove.SceneUpdate`` with one entity per frame, locked to it, holding that frame's shapes
    (:class:`~amosctl.drivers.base.BodyShape`). Foxglove has no capsule: a capsule is a cylinder with a
    sphere at each end."""
    when = json.loads(stamp_json)
    entities: dict[str, dict[str, Any]] = {}
    for shape in shapes:
        entity = entities.get(shape.frame)
        if entity is None:
            entity = {
                "timestamp": when, "frame_id": shape.frame, "id": shape.frame,
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True, "metadata": [],
                **{name: [] for name in SCENE_PRIMITIVES},
            }  # fmt: skip
            entities[shape.frame] = entity
        r, g, b, a = (float(c) for c in shape.rgba)
        color = {"r": r, "g": g, "b": b, "a": a}
        pose = _pose(shape.position, shape.orientation)
        size = _xyz(shape.size)
        if shape.kind == "box":
            entity["cubes"].append({"pose": pose, "size": size, "color": color})
        elif shape.kind == "sphere":
            entity["spheres"].append({"pose": pose, "size": size, "color": color})
        elif shape.kind in ("cylinder", "capsule"):
            entity["cylinders"].append(
                {"pose": pose, "size": size, "bottom_scale": 1.0, "top_scale": 1.0, "color": color}
            )
            if shape.kind == "capsule":
                d, half = float(shape.size[0]), float(shape.size[2]) / 2
                for sign in (-1.0, 1.0):
                    off = _quat_rotate(shape.orientation, (0.0, 0.0, sign * half))
                    centre = [p + o for p, o in zip(shape.position, off, strict=True)]
                    entity["spheres"].append(
                        {"pose": _pose(centre, shape.orientation), "size": _xyz((d, d, d)), "color": color}
                    )
        elif shape.kind == "mesh":
            entity["triangles"].append({
                "pose": pose,
                "points": [_xyz(p) for p in np.asarray(shape.points).tolist()],
                "color": color, "colors": [],
                "indices": [int(i) for i in np.asarray(shape.indices).tolist()],
            })  # fmt: skip
    return json.dumps({"deletions": [], "entities": list(entities.values())}, allow_nan=False).encode()


@dataclass(frozen=True, slots=True)
class Transforms:
    """One ``foxglove.FrameTransforms`` message: the link poses of one step, each in its parent frame."""

    t: float
    """Log time, seconds since the start."""
    children: tuple[str, ...]
    parents: tuple[str, ...]
    translation: np.ndarray
    """(n, 3)"""
    rotation: np.ndarray
    """(n, 4) x, y, z, w"""


def _xyz_of(obj: Any, keys: str, what: str) -> list[float]:
    if type(obj) is not dict:
        raise PayloadError(f"{what} must be an object with {', '.join(keys)}")
    out = []
    for k in keys:
        v = obj.get(k)
        if type(v) not in _NUMBER_TYPES:
            raise PayloadError(f"{what}.{k} must be a number, got {v!r:.40}")
        out.append(float(v))
    return out


def decode_transforms(payload: bytes, t: float) -> Transforms:
    """``/amos/body/tf`` -> :class:`Transforms`, every field checked."""
    obj = loads(payload)
    items = obj.get("transforms")
    if type(items) is not list:
        raise PayloadError("'transforms' must be a list")
    children, parents, trans, rots = [], [], [], []
    for item in items:
        if type(item) is not dict:
            raise PayloadError("a transform must be an object")
        child, parent = item.get("child_frame_id"), item.get("parent_frame_id")
        if not isinstance(child, str) or not isinstance(parent, str):
            raise PayloadError("a transform needs string 'parent_frame_id' and 'child_frame_id'")
        children.append(child)
        parents.append(parent)
        trans.append(_xyz_of(item.get("translation"), "xyz", "translation"))
        rots.append(_xyz_of(item.get("rotation"), "xyzw", "rotation"))
    return Transforms(
        t, tuple(children), tuple(parents),
        np.array(trans, dtype=float).reshape(-1, 3), np.array(rots, dtype=float).reshape(-1, 4),
    )  # fmt: skip
