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
from typing import Any

import numpy as np

from amosctl.robot import N_MOTORS, MotorCommand, SensorReading
from amosctl.runtime.log.schemas import RESERVED_SNAPSHOT_KEYS, SENSOR_ARRAYS

_SLOT = "\x00"
"""Placeholder for one float while a template is built; replaced by ``%r`` or ``%s``."""
_INT = "\x01"
"""Placeholder for one integer (the step) while a template is built; replaced by ``%d``."""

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

    def __init__(self, text: str) -> None:
        self.n_values = text.count(_SLOT)
        escaped = text.replace("%", "%%").replace(_INT, "%d")
        self.fast = escaped.replace(_SLOT, "%r")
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


def _sensor_template(with_joints: bool) -> _Template:
    parts = ['{"step":' + _INT + ',"t":', _SLOT, ',"sensor_t":', _SLOT]
    for name, n in SENSOR_ARRAYS[:3]:
        parts.append(f',"{name}":{_slots(n)}')
    parts.append(',"current_a":' + _SLOT)
    for name, n in SENSOR_ARRAYS[3:]:
        parts.append(f',"{name}":{_slots(n)}')
    parts.append(',"joint_angles":' + (_slots(N_MOTORS) if with_joints else "null") + "}")
    return _Template("".join(parts))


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
    """Encodes (sensors, motors, snapshot) of one step into the three JSON payloads."""

    def __init__(self, snapshot_names: Sequence[str]) -> None:
        self.snapshot_names = check_snapshot_names(snapshot_names)
        self._sensors = _sensor_template(with_joints=False)
        self._sensors_joints = _sensor_template(with_joints=True)
        self._motors = _Template('{"step":' + _INT + ',"values":' + _slots(N_MOTORS) + "}")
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
        if s.joint_angles is None:
            return self._sensors.fill((step,), values)
        values += s.joint_angles.tolist()
        return self._sensors_joints.fill((step,), values)

    def motors(self, step: int, command: MotorCommand) -> bytes:
        return self._motors.fill((step,), command.values.tolist())

    def controller(self, step: int, snapshot: np.ndarray) -> bytes:
        return self._controller.fill((step,), snapshot.tolist())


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


def decode_sensors(payload: bytes) -> tuple[int, float, SensorReading]:
    """``/amos/sensors`` -> (step, log time, reading)."""
    obj = loads(payload)
    arrays = {name: _floats(obj, name, n) for name, n in SENSOR_ARRAYS}
    joints = obj.get("joint_angles")
    reading = SensorReading(
        t=_float(obj, "sensor_t"),
        current_a=_float(obj, "current_a"),
        joint_angles=None if joints is None else _floats(obj, "joint_angles", N_MOTORS),
        **arrays,
    )
    return _step(obj), _float(obj, "t"), reading


def decode_motors(payload: bytes) -> tuple[int, MotorCommand]:
    """``/amos/motors`` -> (step, command)."""
    obj = loads(payload)
    return _step(obj), MotorCommand(_floats(obj, "values", N_MOTORS))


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
