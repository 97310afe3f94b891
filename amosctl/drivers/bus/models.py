"""The servo-model table as data (``models.toml``): control-table addresses, resolution, load scaling.

One entry per servo model the bus drivers know. Everything a driver or the virtual bus does with a model
goes through :class:`ServoModel`: raw ticks <-> degrees, the raw load word -> a signed fraction of the
maximum torque, the raw voltage -> volts, and the one contiguous block of the control table a step reads
per servo (present position, load/current and voltage). The addresses come from the vendors' manuals named
in the file (docs/buses.md#servo-models); a new model is a new table in the file, not code.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, Field, model_validator

from amosctl.errors import ConfigError
from amosctl.tomlconfig import STRICT, load_toml, validate

MODELS_FILE = Path(__file__).resolve().parent / "models.toml"

LOAD_DIRECTION_BIT = 0x400
"""Sign-magnitude load words (AX, STS/SCS): bit 10 set = load in the clockwise (decreasing ticks) sense."""
CURRENT_SIGN_BIT = 0x8000
"""Feetech present current: bit 15 is the direction, the rest the magnitude."""


def _addr(description: str) -> object:
    return Field(..., ge=0, le=1023, description=description)


class ServoModel(BaseModel):
    """One servo model: which protocol speaks to it, where its fields are, and how raw values scale."""

    model_config = STRICT

    name: str = Field("", description="the model's name, the table's key (filled in on load)")
    protocol: Literal["dynamixel1", "dynamixel2", "feetech"] = Field(..., description="bus protocol")
    model_number: int = Field(
        ..., ge=0, le=65535, description="what the servo reports at its model-number address"
    )
    ticks: int = Field(..., ge=2, le=65536, description="raw position steps over range_deg (ticks)")
    range_deg: float = Field(..., gt=0.0, le=360.0, description="angle the position steps span (deg)")
    endian: Literal["little", "big"] = Field("little", description="byte order of words in the control table")
    return_delay_us: float = Field(
        0.0, ge=0.0, le=1000.0, description="factory return delay before a status packet (us)"
    )
    model_number_addr: int = _addr("address of the 2-byte model number")  # type: ignore[assignment]
    firmware_addr: int = _addr("address of the 1-byte firmware version")  # type: ignore[assignment]
    torque_enable_addr: int = _addr("address of the 1-byte torque enable")  # type: ignore[assignment]
    goal_position_addr: int = _addr("address of the goal position")  # type: ignore[assignment]
    position_bytes: Literal[2, 4] = Field(..., description="size of the goal and present position (bytes)")
    present_position_addr: int = _addr("address of the present position")  # type: ignore[assignment]
    present_load_addr: int = _addr("address of the 2-byte present load (or current)")  # type: ignore[assignment]
    load_kind: Literal["signmag", "signed"] = Field(
        ..., description="signmag: 10-bit magnitude with a direction bit; signed: two's complement word"
    )
    load_full_scale: int = Field(..., ge=1, le=65535, description="raw load magnitude at 100 % of max torque")
    present_voltage_addr: int = _addr("address of the present (input) voltage, 0.1 V per unit")  # type: ignore[assignment]
    voltage_bytes: Literal[1, 2] = Field(..., description="size of the present voltage (bytes)")
    present_current_addr: int | None = Field(
        None, ge=0, le=1023, description="address of a 2-byte present current; none: current is estimated"
    )
    current_a_per_unit: float | None = Field(
        None, gt=0.0, le=1.0, description="scale of the present current field (A)"
    )
    stall_current_a: float | None = Field(
        None, gt=0.0, le=100.0, description="current at 100 % load, to estimate current from load (A)"
    )

    compliance_slope_addrs: tuple[Annotated[int, Field(ge=0, le=1023)], ...] = Field(
        (),
        max_length=2,
        description="addresses of the 1-byte compliance slopes (AX: CW 28, CCW 29); none: the model has none",
    )
    compliance_slope_factory: int | None = Field(
        None, ge=0, le=255, description="the slopes' value as the servo leaves the factory"
    )

    @model_validator(mode="after")
    def _current(self) -> ServoModel:
        if (self.present_current_addr is None) != (self.current_a_per_unit is None):
            raise ValueError("present_current_addr and current_a_per_unit go together")
        return self

    # ------------------------------------------------------------------ derived

    @property
    def ticks_per_deg(self) -> float:
        return self.ticks / self.range_deg

    @property
    def max_tick(self) -> int:
        return self.ticks - 1

    @property
    def block(self) -> tuple[int, int]:
        """(start address, length) of the one read per servo and step: position, load, current, voltage."""
        fields = [
            (self.present_position_addr, self.position_bytes),
            (self.present_load_addr, 2),
            (self.present_voltage_addr, self.voltage_bytes),
        ]
        if self.present_current_addr is not None:
            fields.append((self.present_current_addr, 2))
        start = min(a for a, _ in fields)
        end = max(a + n for a, n in fields)
        return start, end - start

    def word(self, value: int, n: int) -> bytes:
        """``value`` as an ``n``-byte control-table word (two's complement for negatives)."""
        return (value % (1 << (8 * n))).to_bytes(n, self.endian)

    def unword(self, data: bytes, signed: bool = False) -> int:
        return int.from_bytes(data, self.endian, signed=signed)

    def field(self, block: bytes, addr: int, n: int, signed: bool = False) -> int:
        """The ``n``-byte field at ``addr`` out of a block read at :attr:`block`."""
        start = self.block[0]
        return self.unword(block[addr - start : addr - start + n], signed)

    def load_fraction(self, raw: int) -> float:
        """A raw present-load word -> signed fraction of max torque, + in the increasing-ticks sense."""
        if self.load_kind == "signed":
            value = raw - 0x10000 if raw & 0x8000 else raw
            return max(-1.0, min(1.0, value / self.load_full_scale))
        magnitude = min(raw & (LOAD_DIRECTION_BIT - 1), self.load_full_scale) / self.load_full_scale
        return -magnitude if raw & LOAD_DIRECTION_BIT else magnitude

    def load_word(self, fraction: float) -> int:
        """The raw present-load word of a signed load fraction (the inverse of :meth:`load_fraction`)."""
        f = max(-1.0, min(1.0, fraction))
        magnitude = int(round(abs(f) * self.load_full_scale))
        if self.load_kind == "signed":
            return (magnitude if f >= 0 else -magnitude) % 0x10000
        return magnitude | (LOAD_DIRECTION_BIT if f < 0 else 0)

    def current_from_raw(self, raw: int) -> float:
        """A raw present-current word -> amperes (magnitude)."""
        assert self.current_a_per_unit is not None
        if self.protocol == "feetech":
            return (raw & (CURRENT_SIGN_BIT - 1)) * self.current_a_per_unit
        value = raw - 0x10000 if raw & 0x8000 else raw
        return abs(value) * self.current_a_per_unit

    def current_word(self, current_a: float) -> int:
        assert self.current_a_per_unit is not None
        return min(int(round(abs(current_a) / self.current_a_per_unit)), 0x7FFF)


@cache
def servo_models() -> dict[str, ServoModel]:
    """Every model of ``models.toml`` by name."""
    data = load_toml(MODELS_FILE)
    return {
        name: validate(ServoModel, {**entry, "name": name}, file=MODELS_FILE, prefix=f"{name}.")
        for name, entry in data.items()
    }


def servo_model(name: str, protocol: str | None = None, field: str = "bus.servo_model") -> ServoModel:
    """The model ``name``; a ConfigError listing the known ones (for ``protocol``, when given) otherwise."""
    models = servo_models()
    fitting = [n for n, m in models.items() if protocol is None or m.protocol == protocol]
    model = models.get(name)
    if model is None or (protocol is not None and model.protocol != protocol):
        why = "unknown servo model" if model is None else f"servo model {name!r} does not speak {protocol}"
        raise ConfigError(f"{why}: {name!r}", field=field, allowed=", ".join(fitting))
    return model


def model_by_number(protocol: str, number: int) -> ServoModel | None:
    """The model of ``protocol`` that reports ``number`` at its model-number address, if known."""
    for model in servo_models().values():
        if model.protocol == protocol and model.model_number == number:
            return model
    return None
