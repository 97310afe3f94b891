"""The MBoard wiring as data: which servo channel drives which joint, which reply byte holds which sensor,
and how raw bytes scale to the units of :class:`~amosctl.robot.SensorReading`.

Two wirings ship as TOML (``wirings/amos2-v2.toml``, ``wirings/amos2-v1.toml``, from the original
``amosIIserialv2/v1`` classes). A profile's ``[mboard]`` section names one with ``wiring = "amos2-v1"``
(``v1``/``v2`` are accepted as short names, or a path to a user's own file) and may override any key of
it, e.g. ``[mboard.motors.TR0] at_minus = 240``; another robot's wiring needs no code change.

:class:`MBoardConfig` validates the *merged* data: the named wiring file first, the overrides on top.
So ``MBoardConfig()`` is the shipped AMOS II v2 wiring with the default timing, and the model can be a
field of the profile (``mboard: MBoardConfig``), with errors naming ``mboard.<key>``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, field_validator, model_validator

from amosctl.errors import ConfigError
from amosctl.robot import MOTOR_NAMES
from amosctl.tomlconfig import STRICT, load_toml, validate

WIRINGS_DIR = Path(__file__).resolve().parent / "wirings"
DEFAULT_WIRING = "amos2-v2"
N_CHANNELS = 32
"""Servo channels on the board, and sensor bytes in a reply (both numbered 1..32)."""

Channel = int
STUCK_HELP = "Flag the channel after this many identical raw reads in a row; 0 = never (steps)."
"""A board channel number, 1..32."""


def _channel_field(description: str) -> Any:
    return Field(..., ge=1, le=N_CHANNELS, description=description)


class MotorChannel(BaseModel):
    """One servo: its channel and the bytes that put it at m = -1 and m = +1 (linear in between)."""

    model_config = STRICT

    channel: Channel = _channel_field("Servo channel on the board (1..32).")
    at_minus: int = Field(..., ge=0, le=255, description="Byte sent for m = -1 (byte).")
    at_plus: int = Field(..., ge=0, le=255, description="Byte sent for m = +1 (byte).")

    @model_validator(mode="after")
    def _distinct(self) -> MotorChannel:
        if self.at_minus == self.at_plus:
            raise ValueError("at_minus and at_plus must differ (the joint would not move)")
        return self


class LinearSensor(BaseModel):
    """A sensor scaled linearly to [0, 1]: value = (raw - raw_at_0) / (raw_at_1 - raw_at_0), clipped.

    A raw byte outside [valid_min, valid_max] is flagged ``out_of_range`` and read as NaN: a value the
    wiring says cannot occur is not trusted. An unchanged raw byte for ``stuck_steps`` reads in a row is
    flagged ``stuck`` (the value is kept: a standing robot's sensors may legitimately not change).
    """

    model_config = STRICT

    channel: Channel | None = Field(
        ..., ge=1, le=N_CHANNELS, description="Reply byte (1..32); omit or null when not wired (reads NaN)."
    )
    raw_at_0: float = Field(..., ge=0.0, le=255.0, description="Raw byte that reads as 0 (byte).")
    raw_at_1: float = Field(..., ge=0.0, le=255.0, description="Raw byte that reads as 1 (byte).")
    valid_min: int = Field(0, ge=0, le=255, description="Smallest plausible raw byte (byte).")
    valid_max: int = Field(255, ge=0, le=255, description="Largest plausible raw byte (byte).")
    stuck_steps: int = Field(0, ge=0, le=1_000_000, description=STUCK_HELP)

    @model_validator(mode="after")
    def _check(self) -> LinearSensor:
        if self.raw_at_0 == self.raw_at_1:
            raise ValueError("raw_at_0 and raw_at_1 must differ")
        if self.valid_min > self.valid_max:
            raise ValueError("valid_min must not exceed valid_max")
        return self


class LegSensors(BaseModel):
    """One linear sensor per leg, in the paper's leg names (original names in the wiring comments)."""

    model_config = STRICT

    R1: LinearSensor
    R2: LinearSensor
    R3: LinearSensor
    L1: LinearSensor
    L2: LinearSensor
    L3: LinearSensor


class UltrasonicSensors(BaseModel):
    """The two front ultrasonic sensors (original FR_us, FL_us)."""

    model_config = STRICT

    right: LinearSensor
    left: LinearSensor


class LightSensors(BaseModel):
    """The three light sensors (original L_ps, M_ps, R_ps)."""

    model_config = STRICT

    left: LinearSensor
    middle: LinearSensor
    right: LinearSensor


class CurrentSensor(BaseModel):
    """The mean motor current from a Hall sensor: I = (raw * volts_per_count - zero_v) / volts_per_amp.

    Defaults are the ZAP-25 formula of the original code, I = (raw*5/256 - 2.5)/0.037 A (one count is
    about 0.53 A). A current beyond the sensor's rated ``max_abs_a`` is flagged and read as NaN.
    """

    model_config = STRICT

    channel: Channel | None = Field(
        ..., ge=1, le=N_CHANNELS, description="Reply byte (1..32); null when not wired (reads NaN)."
    )
    volts_per_count: float = Field(5.0 / 256.0, gt=0.0, le=1.0, description="ADC step (V/count).")
    zero_v: float = Field(2.5, ge=0.0, le=10.0, description="Sensor output at zero current (V).")
    volts_per_amp: float = Field(0.037, gt=0.0, le=10.0, description="Sensor sensitivity (V/A).")
    max_abs_a: float = Field(25.0, gt=0.0, le=1000.0, description="Rated measuring range, +- (A).")
    stuck_steps: int = Field(0, ge=0, le=1_000_000, description=STUCK_HELP)


class InclinometerAxis(BaseModel):
    """One inclinometer axis, DEN conversion: incl = sign * (raw - center); deg = asin(incl*pi/180)*180/pi.

    A raw byte for which |incl*pi/180| > 1 has no angle: it is flagged and read as NaN.
    """

    model_config = STRICT

    channel: Channel | None = Field(
        ..., ge=1, le=N_CHANNELS, description="Reply byte (1..32); null when not wired (reads NaN)."
    )
    center: float = Field(131.0, ge=0.0, le=255.0, description="Raw byte when level (byte).")
    sign: Literal[-1, 1] = Field(-1, description="+1 if the angle grows with the raw byte, -1 if it falls.")


class Inclinometer(BaseModel):
    """Body roll and pitch. ``installed = false`` reads NaN whatever the channels carry."""

    model_config = STRICT

    installed: bool = Field(False, description="Whether an inclinometer is fitted and wired.")
    roll: InclinometerAxis
    pitch: InclinometerAxis


class MBoardSensors(BaseModel):
    """Where each sensor of :class:`~amosctl.robot.SensorReading` is in the 32-byte reply, and its scaling."""

    model_config = STRICT

    foot_contact: LegSensors
    ultrasonic: UltrasonicSensors
    ir: LegSensors
    light: LightSensors
    current: CurrentSensor
    inclinometer: Inclinometer


def wiring_path(name_or_path: str) -> Path:
    """Resolve a shipped wiring name (``amos2-v2``, short ``v2``) or a path to a wiring TOML file."""
    text = str(name_or_path)
    looks_like_path = "/" in text or "\\" in text or text.endswith(".toml")
    if looks_like_path:
        path = Path(text).expanduser()
        if not path.is_file():
            raise ConfigError("wiring file not found", file=path, field="mboard.wiring")
        return path
    name = f"amos2-{text}" if text in ("v1", "v2") else text
    path = WIRINGS_DIR / f"{name}.toml"
    if not path.is_file():
        raise ConfigError(
            f"no MBoard wiring named {text!r}", field="mboard.wiring", allowed=", ".join(shipped_wirings())
        )
    return path


def shipped_wirings() -> list[str]:
    """Names of the shipped wiring tables."""
    return sorted(p.stem for p in WIRINGS_DIR.glob("*.toml"))


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


SAFE_PORT_URLS = ("loop://",)
"""pyserial URL schemes a port may use without ``--allow-port-url``: the loopback, for tests."""

PORT_ALLOWED = (
    "a serial device path such as /dev/ttyUSB0, or loop://; other pyserial URLs need --allow-port-url"
)


def check_port(port: str, allow_url: bool, source: str = "--port / mboard.port") -> str:
    """``port`` if it may be opened: a device path, ``loop://``, or (only with ``allow_url``, the
    command line's ``--allow-port-url``) any other pyserial URL.

    pyserial opens URLs as well as paths, and some of them act beyond the serial line:
    ``spy://DEV?file=PATH`` writes a hex dump over any file, ``socket://`` connects over the network. A
    profile is shared as a plain file, so its ``[mboard] port`` alone must not be able to do either
    (docs/limits.md#serial-ports).
    """
    if "\0" in port or not port.strip():
        raise ConfigError(f"not a port: {port!r}", field=source, allowed=PORT_ALLOWED)
    if "://" in port and not allow_url and not port.startswith(SAFE_PORT_URLS):
        scheme = port.split("://", 1)[0]
        raise ConfigError(
            f"refusing the pyserial URL {port!r} ({scheme}:// can reach beyond the serial line)",
            field=source,
            allowed=PORT_ALLOWED,
        )
    return port


class MBoardConfig(BaseModel):
    """Everything the MBoard driver and the virtual board need: link, timing, fault policy and wiring.

    Validated from the named ``wiring`` file merged with the given keys (see the module docstring).
    """

    model_config = STRICT

    wiring: str = Field(
        DEFAULT_WIRING, description="The wiring table this config starts from: a shipped name or a path."
    )
    revision: Literal["v1", "v2"] = Field(..., description="AMOS II board revision the wiring is for.")
    port: str | None = Field(
        None,
        description=(
            "serial device (/dev/ttyUSB0) or loop://; another pyserial URL (socket://host:port, "
            "rfc2217://, spy://) only with --allow-port-url, see docs/limits.md#serial-ports"
        ),
    )
    baud: int = Field(57600, ge=1200, le=4_000_000, description="Line speed, 8N1 (bit/s).")
    reply_timeout_s: float = Field(
        0.020,
        gt=0.0,
        le=1.0,
        description=(
            "Longest wait for a complete 33-byte sensor reply; longer is a failed step (s). The reply's own "
            "wire time is 5.7 ms at 57.6 kb/s; USB adapters add their latency timer (FTDI: 16 ms unless "
            "lowered)."
        ),
    )
    resync_quiet_s: float = Field(
        0.002,
        ge=0.0,
        le=0.1,
        description=(
            "After garbage, a candidate frame (33 bytes ending in the sync byte) is accepted only when no "
            "further byte arrives for this long (s)."
        ),
    )
    write_timeout_s: float = Field(
        0.050, gt=0.0, le=1.0, description="Longest a write may block before the step fails (s)."
    )
    wait_before_motor_s: float = Field(
        0.010, ge=0.0, le=0.1, description="Pause before each motor frame, as the original code (s)."
    )
    wait_after_motor_s: float = Field(
        0.010, ge=0.0, le=0.1, description="Pause after each motor frame, as the original code (s)."
    )
    ctr_offset: float = Field(
        -0.1,
        ge=-1.0,
        le=1.0,
        description="Added to the six CTr motor values before clipping and scaling (original: -0.1) (m).",
    )
    park_pose: list[float] | None = Field(
        None,
        description=(
            "19 motor values (m, motor order) sent on close; null repeats the last command sent (the loop "
            "has already moved the legs to its park pose), and sends nothing if none was ever sent."
        ),
    )
    motors: dict[str, MotorChannel] = Field(..., description="Motor name (TR0..FL2, BJ) -> servo channel.")
    sensors: MBoardSensors

    @model_validator(mode="before")
    @classmethod
    def _start_from_wiring(cls, data: Any) -> Any:
        """Merge the given keys over the wiring file they name (``wiring``, default amos2-v2)."""
        if not isinstance(data, dict):
            return data
        name = data.get("wiring", DEFAULT_WIRING)
        if not isinstance(name, str):
            return data  # the field validator reports the wrong type
        base = load_toml(wiring_path(name))
        merged = _deep_merge(base, data)
        merged["wiring"] = name
        return merged

    @field_validator("motors")
    @classmethod
    def _all_motors(cls, motors: dict[str, MotorChannel]) -> dict[str, MotorChannel]:
        unknown = sorted(set(motors) - set(MOTOR_NAMES))
        if unknown:
            raise ValueError(f"unknown motor {unknown[0]!r} (motors are {', '.join(MOTOR_NAMES)})")
        missing = [m for m in MOTOR_NAMES if m not in motors]
        if missing:
            raise ValueError(f"no channel for motor(s) {', '.join(missing)}")
        seen: dict[int, str] = {}
        for name in MOTOR_NAMES:
            ch = motors[name].channel
            if ch in seen:
                raise ValueError(f"motors {seen[ch]} and {name} share servo channel {ch}")
            seen[ch] = name
        return {name: motors[name] for name in MOTOR_NAMES}

    @field_validator("park_pose")
    @classmethod
    def _park_pose(cls, pose: list[float] | None) -> list[float] | None:
        if pose is None:
            return None
        if len(pose) != len(MOTOR_NAMES):
            raise ValueError(f"needs {len(MOTOR_NAMES)} values (motor order), got {len(pose)}")
        if not all(-1.0 <= v <= 1.0 for v in pose):
            raise ValueError("values must be inside [-1, 1]")
        return pose


def load_mboard_config(
    overrides: dict[str, Any] | None = None, *, wiring: str | None = None, file: str | Path | None = None
) -> MBoardConfig:
    """Build the MBoard config from a profile's ``[mboard]`` table (or nothing) and an optional wiring name.

    ``wiring`` (e.g. from ``--wiring``) replaces the table's own ``wiring`` key. Errors are ConfigErrors
    naming ``file`` and ``mboard.<key>``.
    """
    data = dict(overrides or {})
    if wiring is not None:
        data["wiring"] = wiring
    return validate(MBoardConfig, data, file=file, prefix="mboard")
