"""What an amosctl log contains, as data: topic names, schema names and the JSON Schema of every channel.

Every channel uses schema encoding ``jsonschema`` and message encoding ``json`` (what Foxglove reads
natively). JSON has no NaN or infinity, so numbers are encoded as:

- NaN  -> ``null`` (decoded back to NaN),
- +inf -> ``1e999`` and -inf -> ``-1e999``: valid JSON number tokens that every JSON parser (Python,
  JavaScript/Foxglove) reads as +/-infinity, so infinities round-trip with their sign.

Finite floats are written with Python's shortest round-trip ``repr``, so every float64 reads back bit for bit.

One log step is three messages with the same log time and ``sequence = step``: ``/amos/sensors``,
``/amos/motors`` and ``/amos/controller`` (the controller snapshot, one JSON key per signal so Foxglove
can plot ``/amos/controller.<name>``; Foxglove quotes a name with other characters than letters, digits,
``_`` and ``-``, e.g. ``/amos/controller."cpg.C1"``). Events and camera frames have their own topics.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from amosctl.robot import MOTOR_NAMES, N_LEGS, N_MOTORS
from amosctl.robot import SENSOR_ARRAYS as SENSOR_ARRAY_NAMES

LOG_FORMAT_VERSION = "1"
"""Version of this layout; bumped when a topic or field changes meaning."""

RUN_METADATA = "amosctl.run"
"""Name of the metadata record written first in every log (version, profile, calibration, ...)."""

TOPIC_SENSORS = "/amos/sensors"
TOPIC_MOTORS = "/amos/motors"
TOPIC_CONTROLLER = "/amos/controller"
TOPIC_EVENTS = "/amos/events"
TOPIC_CAMERA = "/amos/camera"

SCHEMA_SENSORS = "amos.Sensors"
SCHEMA_MOTORS = "amos.MotorCommand"
SCHEMA_CONTROLLER = "amos.ControllerSnapshot"
SCHEMA_EVENT = "amos.Event"
SCHEMA_CAMERA = "foxglove.CompressedImage"
"""Foxglove's built-in image type: its Image panel recognises the channel by this exact name."""

SENSOR_ARRAYS: tuple[tuple[str, int], ...] = tuple(
    (name, len(SENSOR_ARRAY_NAMES[name]))
    for name in ("foot_contact", "ultrasonic", "ir", "inclinometer_deg", "light")
)
"""The fixed-length array fields of :class:`~amosctl.robot.SensorReading` and their lengths, in payload
order (the order is the log format's; the fields and lengths are :data:`amosctl.robot.SENSOR_ARRAYS`)."""

RESERVED_SNAPSHOT_KEYS = frozenset({"step"})
"""Keys of the controller message that are not snapshot signals."""

_NUMBER = {"type": "number", "description": "null = NaN (missing); 1e999 / -1e999 = +/-inf"}
"""A float field. The type is plain ``number``, not ``["number", "null"]``: Foxglove's JSON Schema parser
accepts only a single type per field (it rejects type lists, ``null``, ``$ref`` and object fields without
``properties``), so NaN-as-null is this convention, stated in the description, not in the type."""


def _array(n: int, description: str) -> dict[str, Any]:
    return {"type": "array", "items": _NUMBER, "minItems": n, "maxItems": n, "description": description}


def sensors_schema() -> dict[str, Any]:
    """JSON Schema of ``/amos/sensors`` (one :class:`~amosctl.robot.SensorReading` plus step and log time)."""
    return {
        "title": SCHEMA_SENSORS,
        "description": "One step's sensor values, normalised (see amosctl.robot.SensorReading).",
        "type": "object",
        "properties": {
            "step": {"type": "integer", "minimum": 0, "description": "controller step index"},
            "t": {"type": "number", "description": "log time, seconds since run start"},
            "sensor_t": {**_NUMBER, "description": "driver time of the reading (s)"},
            "foot_contact": _array(N_LEGS, "per leg R1..L3, 1 = foot on the ground"),
            "ultrasonic": _array(2, "front ultrasonic (right, left), 0 = nothing within 0.4 m"),
            "ir": _array(N_LEGS, "leg IR per leg, 1 = obstacle a few mm away"),
            "current_a": {**_NUMBER, "description": "mean motor current (A)"},
            "inclinometer_deg": _array(2, "body roll and pitch (deg)"),
            "light": _array(3, "light sensors (left, middle, right), 1 = brightest"),
            "joint_angles": {
                "type": "array",
                "items": _NUMBER,
                "minItems": N_MOTORS,
                "maxItems": N_MOTORS,
                "description": "measured joint positions (motor units, motor order); null if not reported",
            },
        },
        "required": ["step", "t", "sensor_t", "current_a", "joint_angles", *(n for n, _ in SENSOR_ARRAYS)],
        "additionalProperties": False,
    }


def motors_schema() -> dict[str, Any]:
    """JSON Schema of ``/amos/motors`` (one :class:`~amosctl.robot.MotorCommand`)."""
    return {
        "title": SCHEMA_MOTORS,
        "description": "The 19 normalised motor values in [-1, 1], order " + " ".join(MOTOR_NAMES),
        "type": "object",
        "properties": {
            "step": {"type": "integer", "minimum": 0, "description": "controller step index"},
            "values": _array(N_MOTORS, "motor values, order " + " ".join(MOTOR_NAMES)),
        },
        "required": ["step", "values"],
        "additionalProperties": False,
    }


def controller_schema(snapshot_names: Sequence[str]) -> dict[str, Any]:
    """JSON Schema of ``/amos/controller``: one number per snapshot signal, in the given order."""
    properties: dict[str, Any] = {"step": {"type": "integer", "minimum": 0, "description": "controller step"}}
    for name in snapshot_names:
        properties[name] = _NUMBER
    return {
        "title": SCHEMA_CONTROLLER,
        "description": "The controller's internal signals after this step (CPG, PSN/VRN, forward models...).",
        "type": "object",
        "properties": properties,
        "required": list(properties),
        "additionalProperties": False,
    }


def event_schema() -> dict[str, Any]:
    """JSON Schema of ``/amos/events`` (gait switch, searching/elevation onset, fault, terrain label, ...)."""
    return {
        "title": SCHEMA_EVENT,
        "description": "Something that happened at one instant of the run.",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "log time, seconds since run start"},
            "kind": {"type": "string", "description": "event kind, e.g. gait_switch, searching_onset, fault"},
            "data": {
                "type": "object",
                "properties": {},
                "description": "kind-specific details (numbers: null = NaN)",
            },
        },
        "required": ["t", "kind", "data"],
        "additionalProperties": False,
    }


def camera_schema() -> dict[str, Any]:
    """Foxglove's JSON Schema of ``foxglove.CompressedImage`` (timestamp, frame_id, base64 data, format)."""
    return {
        "title": SCHEMA_CAMERA,
        "description": "A compressed image",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object",
                "title": "time",
                "properties": {
                    "sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
                },
                "description": "Timestamp of image",
            },
            "frame_id": {"type": "string", "description": "Frame of reference for the image"},
            "data": {"type": "string", "contentEncoding": "base64", "description": "Compressed image data"},
            "format": {"type": "string", "description": "Image format (jpeg, png)"},
        },
    }
