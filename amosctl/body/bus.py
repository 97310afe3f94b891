"""The ``[bus]`` section of a body file: which serial servo bus the body's joints sit on.

A body driven by Dynamixel or Feetech serial bus servos names the protocol, the baud rate, the servo model
(a key of the servo-model table in ``amosctl/drivers/bus``) and, per motor of the controller's 19-motor order
that this body has, the servo's bus ID, its direction and the raw position at joint angle 0 deg. The bus
drivers turn the controller's normalised motor values into ticks with it; ``calibrate-joints`` rewrites the
``direction`` and ``zero_tick`` entries (docs/buses.md#calibrating-the-joints).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field, field_validator, model_validator

from amosctl.robot import MOTOR_NAMES
from amosctl.tomlconfig import STRICT

BusProtocol = Literal["dynamixel1", "dynamixel2", "feetech"]
"""Dynamixel Protocol 1.0, Dynamixel Protocol 2.0, Feetech STS/SCS (docs/buses.md#protocols)."""

MAX_BUS_ID = 252
"""Highest ID a servo may have: 253 is reserved in Dynamixel Protocol 2.0, 254 is broadcast on all three."""

MAX_TICK = 4095
"""Largest raw position of any supported model (12-bit encoders; 10-bit models stay below 1024)."""


class ServoEntry(BaseModel):
    """One joint's servo on the bus."""

    model_config = STRICT

    id: int = Field(..., ge=0, le=MAX_BUS_ID, description="servo ID on the bus (0..252)")
    direction: Literal[-1, 1] = Field(
        1, description="+1 when increasing ticks move the joint in the controller's + sense, else -1"
    )
    zero_tick: int = Field(
        ..., ge=0, le=MAX_TICK, description="raw present position at joint angle 0 deg (ticks)"
    )


class BusSpec(BaseModel):
    """The body's servo bus: protocol, line speed, servo model, timeout and the per-motor servo table."""

    model_config = STRICT

    protocol: BusProtocol = Field(..., description="bus protocol: dynamixel1, dynamixel2 or feetech")
    baud: int = Field(1_000_000, ge=9600, le=4_500_000, description="line speed (bit/s)")
    servo_model: str = Field(
        ..., min_length=1, description="servo model, a key of the table in amosctl/drivers/bus/models.toml"
    )
    timeout_ms: float = Field(
        10.0,
        gt=0.0,
        le=1000.0,
        description="time each servo has to send its status packet, beyond the packets' wire time (ms)",
    )
    servos: dict[str, ServoEntry] = Field(
        ..., min_length=1, description="per motor name of the 19-motor order (TR0..BJ): its servo on the bus"
    )
    compliance_slope: int | None = Field(
        None,
        ge=2,
        le=254,
        description="compliance slope written to every servo at start (AX series: 2, 4, ..., 128 are its "
        "levels), the stiffness [servo] kp_nm_per_rad models; none: leave the servos' own setting",
    )

    @field_validator("servos")
    @classmethod
    def _known_motors(cls, servos: dict[str, ServoEntry]) -> dict[str, ServoEntry]:
        unknown = sorted(set(servos) - set(MOTOR_NAMES))
        if unknown:
            raise ValueError(f"unknown motor name(s) {', '.join(unknown)}; allowed: {', '.join(MOTOR_NAMES)}")
        return servos

    @model_validator(mode="after")
    def _unique_ids(self) -> BusSpec:
        seen: dict[int, str] = {}
        for name, entry in self.servos.items():
            if entry.id in seen:
                raise ValueError(
                    f"servo id {entry.id} used twice ({seen[entry.id]} and {name}); ids must be unique"
                )
            seen[entry.id] = name
        return self

    def motor_indices(self) -> list[int]:
        """Indices into the 19-motor order of the motors this bus drives, in that order."""
        return [i for i, name in enumerate(MOTOR_NAMES) if name in self.servos]

    def ids(self) -> list[int]:
        """The servo IDs in the 19-motor order (the order of :meth:`motor_indices`)."""
        return [self.servos[MOTOR_NAMES[i]].id for i in self.motor_indices()]
