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

Format 2 names every value, so a Foxglove plot reads ``/amos/sensors.R1.foot_contact`` and
``/amos/motors.TR0`` rather than an array index: sensors per leg (``R1: {foot_contact, ir}``), per axis
(``inclinometer_deg: {roll, pitch}``) and per joint (``joint_angles: {TR0, ...}``, left out when the
body does not report them); motors one key per joint. Format 1 (arrays in the order of
:data:`amosctl.robot.SENSOR_ARRAYS` and :data:`amosctl.robot.MOTOR_NAMES`) is still read.

A simulator run adds the body the simulator knows, in Foxglove's own schemas where one exists so its 3D
panel shows the robot with no setup: ``/amos/body/tf`` (``foxglove.FrameTransforms``: world -> trunk ->
segments, one transform per link, every :data:`TF_EVERY_STEPS` steps), ``/amos/body/pose``
(``foxglove.PoseInFrame``, the trunk in the world, every step), ``/amos/body/feet`` (foot positions and
normal forces), ``/amos/body/joints`` (joint angles in radians) and ``/amos/scene``
(``foxglove.SceneUpdate``: the body's and the world's shapes, once at the start, each entity locked to
its link's frame). A body that does not know its pose (MBoard) logs none of them.

Log times are real times: the wall clock when the log was opened (``log_start_ns`` in the run metadata)
plus the step's log time, so Foxglove's timeline reads as the date of the run. The ``t`` fields inside
messages stay seconds since the start. Format 1 logs started at 0 (1970).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from amosctl.robot import LEG_NAMES, MOTOR_NAMES
from amosctl.robot import SENSOR_ARRAYS as SENSOR_ARRAY_NAMES

LOG_FORMAT_VERSION = "2"
"""Version of this layout; bumped when a topic or field changes meaning (2: named fields, body topics,
real log times)."""

READABLE_FORMATS = ("1", "2")
"""The log formats this amosctl reads."""

LOG_START_KEY = "log_start_ns"
"""Run metadata key: wall clock (ns since 1970) at log time 0; absent in format 1 (which started at 0)."""

TF_EVERY_STEPS = 2
"""The link transforms are logged every this many steps (13.4 Hz at the 37.2 ms step): they are the
largest message of a step (26 transforms), and half the rate still shows the stepping smoothly in the 3D
panel and the video. The trunk pose, feet and joints are logged every step."""

RUN_METADATA = "amosctl.run"
"""Name of the metadata record written first in every log (version, profile, calibration, ...)."""

TOPIC_SENSORS = "/amos/sensors"
TOPIC_MOTORS = "/amos/motors"
TOPIC_CONTROLLER = "/amos/controller"
TOPIC_EVENTS = "/amos/events"
TOPIC_CAMERA = "/amos/camera"
TOPIC_BODY_TF = "/amos/body/tf"
TOPIC_BODY_POSE = "/amos/body/pose"
TOPIC_BODY_FEET = "/amos/body/feet"
TOPIC_BODY_JOINTS = "/amos/body/joints"
TOPIC_SCENE = "/amos/scene"

SCHEMA_SENSORS = "amos.Sensors"
SCHEMA_MOTORS = "amos.MotorCommand"
SCHEMA_CONTROLLER = "amos.ControllerSnapshot"
SCHEMA_EVENT = "amos.Event"
SCHEMA_CAMERA = "foxglove.CompressedImage"
"""Foxglove's built-in image type: its Image panel recognises the channel by this exact name."""
SCHEMA_TF = "foxglove.FrameTransforms"
SCHEMA_POSE = "foxglove.PoseInFrame"
SCHEMA_FEET = "amos.Feet"
SCHEMA_JOINTS = "amos.JointAngles"
SCHEMA_SCENE = "foxglove.SceneUpdate"

SENSOR_ARRAYS: tuple[tuple[str, int], ...] = tuple(
    (name, len(SENSOR_ARRAY_NAMES[name]))
    for name in ("foot_contact", "ultrasonic", "ir", "inclinometer_deg", "light")
)
"""The fixed-length array fields of :class:`~amosctl.robot.SensorReading` and their lengths, in payload
order (the order is the log format's; the fields and lengths are :data:`amosctl.robot.SENSOR_ARRAYS`)."""

SENSOR_PER_LEG = ("foot_contact", "ir")
"""Sensor arrays logged per leg in format 2 (``R1: {foot_contact, ir}``); the others per element name."""

RESERVED_SNAPSHOT_KEYS = frozenset({"step"})
"""Keys of the controller message that are not snapshot signals."""

_NUMBER = {"type": "number", "description": "null = NaN (missing); 1e999 / -1e999 = +/-inf"}
"""A float field. The type is plain ``number``, not ``["number", "null"]``: Foxglove's JSON Schema parser
accepts only a single type per field (it rejects type lists, ``null``, ``$ref`` and object fields without
``properties``), so NaN-as-null is this convention, stated in the description, not in the type."""


def _array(n: int, description: str) -> dict[str, Any]:
    return {"type": "array", "items": _NUMBER, "minItems": n, "maxItems": n, "description": description}


def _named(names: Sequence[str], description: str, unit: str = "") -> dict[str, Any]:
    """An object with one number per name (Foxglove plots ``field.name``)."""
    item = {**_NUMBER, "description": unit} if unit else _NUMBER
    return {
        "type": "object",
        "description": description,
        "properties": dict.fromkeys(names, item),
        "required": list(names),
        "additionalProperties": False,
    }


def sensors_schema() -> dict[str, Any]:
    """JSON Schema of ``/amos/sensors`` (one :class:`~amosctl.robot.SensorReading` plus step and log time)."""
    legs = {
        leg: _named(SENSOR_PER_LEG, f"leg {leg}: foot_contact 1 = on the ground, ir 1 = obstacle close")
        for leg in LEG_NAMES
    }
    return {
        "title": SCHEMA_SENSORS,
        "description": "One step's sensor values, normalised (see amosctl.robot.SensorReading).",
        "type": "object",
        "properties": {
            "step": {"type": "integer", "minimum": 0, "description": "controller step index"},
            "t": {"type": "number", "description": "log time, seconds since run start"},
            "sensor_t": {**_NUMBER, "description": "driver time of the reading (s)"},
            **legs,
            "ultrasonic": _named(SENSOR_ARRAY_NAMES["ultrasonic"], "front ultrasonic, 0 = nothing in 0.4 m"),
            "current_a": {**_NUMBER, "description": "mean motor current (A)"},
            "inclinometer_deg": _named(SENSOR_ARRAY_NAMES["inclinometer_deg"], "body roll and pitch (deg)"),
            "light": _named(SENSOR_ARRAY_NAMES["light"], "light sensors, 1 = brightest"),
            "joint_angles": _named(
                MOTOR_NAMES, "measured joint positions (motor units); absent when the body reports none"
            ),
        },
        "required": [
            "step",
            "t",
            "sensor_t",
            *LEG_NAMES,
            "ultrasonic",
            "current_a",
            "inclinometer_deg",
            "light",
        ],  # fmt: skip
        "additionalProperties": False,
    }


def motors_schema() -> dict[str, Any]:
    """JSON Schema of ``/amos/motors`` (one :class:`~amosctl.robot.MotorCommand`, one key per joint)."""
    properties: dict[str, Any] = {"step": {"type": "integer", "minimum": 0, "description": "controller step"}}
    properties.update(dict.fromkeys(MOTOR_NAMES, _NUMBER))
    return {
        "title": SCHEMA_MOTORS,
        "description": "The 19 normalised motor values in [-1, 1], one key per joint",
        "type": "object",
        "properties": properties,
        "required": list(properties),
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


# ------------------------------------------------------------------ the body (simulator runs)
# Foxglove's own schemas, restated from its documented message schemas (docs/logging.md#the-body-in-the-log
# lists the fields); the 3D panel recognises a channel by the exact schema name.


def _object(title: str, fields: dict[str, Any], description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"title": title, "type": "object", "properties": fields, "required": list(fields)}
    if description:
        out["description"] = description
    return out


def _time(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": description,
    }


def _vector3(title: str = "foxglove.Vector3") -> dict[str, Any]:
    return _object(title, {k: {"type": "number"} for k in "xyz"})


def _quaternion() -> dict[str, Any]:
    return _object("foxglove.Quaternion", {k: {"type": "number"} for k in "xyzw"})


def _pose() -> dict[str, Any]:
    return _object("foxglove.Pose", {"position": _vector3(), "orientation": _quaternion()})


def _color() -> dict[str, Any]:
    return _object("foxglove.Color", {k: {"type": "number"} for k in "rgba"})


def _items(item: dict[str, Any], description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "array", "items": item}
    if description:
        out["description"] = description
    return out


def tf_schema() -> dict[str, Any]:
    """``foxglove.FrameTransforms``: ``transforms`` [{timestamp, parent_frame_id, child_frame_id,
    translation {x, y, z}, rotation {x, y, z, w}}]; the child frame's pose in its parent's frame."""
    transform = _object(
        "foxglove.FrameTransform",
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": _vector3(),
            "rotation": _quaternion(),
        },
        "A transform between two reference frames in 3D space",
    )
    return {**_object(SCHEMA_TF, {"transforms": _items(transform, "Array of transforms")}),
            "description": "An array of FrameTransform messages"}  # fmt: skip


def pose_schema() -> dict[str, Any]:
    """``foxglove.PoseInFrame``: the trunk's pose in ``world`` (also the plots' body path)."""
    return _object(
        SCHEMA_POSE,
        {"timestamp": _time("Timestamp of pose"), "frame_id": {"type": "string"}, "pose": _pose()},
        "A timestamped pose for an object or reference frame in 3D space",
    )


def feet_schema() -> dict[str, Any]:
    """``/amos/body/feet``: each foot's centre in world coordinates (m) and its normal force (N)."""
    foot = _named(("x", "y", "z", "force_n"), "foot centre in the world (m) and normal force (N)")
    return {
        "title": SCHEMA_FEET,
        "description": "Foot positions and contact forces the simulator computed, legs R1..L3",
        "type": "object",
        "properties": {
            "step": {"type": "integer", "minimum": 0, "description": "controller step"},
            "t": {"type": "number", "description": "log time, seconds since run start"},
            **dict.fromkeys(LEG_NAMES, foot),
        },
        "required": ["step", "t", *LEG_NAMES],
        "additionalProperties": False,
    }


def joints_schema() -> dict[str, Any]:
    """``/amos/body/joints``: the simulated joint angles, radians, one key per joint."""
    properties: dict[str, Any] = {
        "step": {"type": "integer", "minimum": 0, "description": "controller step"},
        "t": {"type": "number", "description": "log time, seconds since run start"},
    }
    properties.update({name: {**_NUMBER, "description": "rad"} for name in MOTOR_NAMES})
    return {
        "title": SCHEMA_JOINTS,
        "description": "Joint angles the simulator computed (rad)",
        "type": "object",
        "properties": properties,
        "required": list(properties),
        "additionalProperties": False,
    }


SCENE_PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
"""Every primitive list of a ``foxglove.SceneEntity``; amosctl fills cubes, spheres, cylinders and
triangles and writes the others empty."""


def scene_schema() -> dict[str, Any]:
    """``foxglove.SceneUpdate``: ``deletions`` and ``entities`` (SceneEntity: timestamp, frame_id, id,
    lifetime, frame_locked, metadata and the primitive lists). Only the primitives amosctl writes are
    spelled out; the others are arrays of objects."""
    color = _color()
    cube = _object("foxglove.CubePrimitive", {"pose": _pose(), "size": _vector3(), "color": color})
    sphere = _object("foxglove.SpherePrimitive", {"pose": _pose(), "size": _vector3(), "color": color})
    cylinder = _object(
        "foxglove.CylinderPrimitive",
        {"pose": _pose(), "size": _vector3(), "bottom_scale": {"type": "number"},
         "top_scale": {"type": "number"}, "color": color},
    )  # fmt: skip
    triangles = _object(
        "foxglove.TriangleListPrimitive",
        {"pose": _pose(), "points": _items(_vector3("foxglove.Point3")), "color": color,
         "colors": _items(color), "indices": _items({"type": "integer", "minimum": 0})},
    )  # fmt: skip
    other = {"type": "object", "properties": {}}
    primitives = {name: _items(other) for name in SCENE_PRIMITIVES}
    primitives.update(cubes=_items(cube), spheres=_items(sphere), cylinders=_items(cylinder),
                      triangles=_items(triangles))  # fmt: skip
    entity = _object(
        "foxglove.SceneEntity",
        {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": {"type": "string", "description": "Frame of reference"},
            "id": {"type": "string", "description": "Identifier for the entity"},
            "lifetime": {"type": "object", "title": "duration", "properties": {
                "sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
            "frame_locked": {"type": "boolean"},
            "metadata": _items(_object("foxglove.KeyValuePair", {"key": {"type": "string"},
                                                                 "value": {"type": "string"}})),
            **primitives,
        },
        "A visual element in a 3D scene",
    )  # fmt: skip
    deletion = _object(
        "foxglove.SceneEntityDeletion",
        {
            "timestamp": _time("Timestamp of the deletion"),
            "type": {"type": "integer"},
            "id": {"type": "string"},
        },  # fmt: skip
    )
    return _object(
        SCHEMA_SCENE,
        {"deletions": _items(deletion), "entities": _items(entity)},
        "An update to the entities displayed in a 3D scene",
    )
