"""The sensor channels of a reply by name: the one table of ``foot_contact.R1`` ... ``inclinometer.pitch``.

A channel name joins three things that would otherwise be spelled out separately: the wiring table that
says where the sensor is (``[sensors.foot_contact.R1]``), the :class:`~amosctl.robot.SensorReading` value
it becomes (``foot_contact[0]``), and the name a flag or ``mboard-check`` shows. The codec, the stuck
monitor and the commands all iterate :data:`SENSOR_CHANNELS` instead of writing the names again.
"""

from __future__ import annotations

from dataclasses import dataclass

from amosctl.drivers.mboard.wiring import CurrentSensor, InclinometerAxis, LinearSensor, MBoardSensors
from amosctl.robot import INCLINOMETER_AXES, SENSOR_ARRAYS, SensorReading

LINEAR_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = tuple(
    (name, SENSOR_ARRAYS[name]) for name in ("foot_contact", "ultrasonic", "ir", "light")
)
"""The sensors scaled linearly to [0, 1]: a ``[sensors]`` table (also the SensorReading array) and the
names of its elements in array order."""


@dataclass(frozen=True, slots=True)
class SensorChannel:
    """One sensor of the reply: its name, where the wiring describes it, and where its value goes."""

    name: str
    """``foot_contact.R1``, ``current``, ``inclinometer.roll``: the name of flags and of ``mboard-check``."""
    table: str
    """Key of the wiring's ``[sensors]`` table: ``foot_contact``, ``current``, ``inclinometer``."""
    key: str | None
    """Key inside that table (``R1``, ``roll``); None for the single current sensor."""
    field: str
    """The :class:`~amosctl.robot.SensorReading` attribute: ``foot_contact``, ``current_a``, ..."""
    index: int | None
    """Element of that attribute's array; None for a scalar."""
    unit: str
    """Unit of the decoded value: ``0..1``, ``A`` or ``deg``."""

    def spec(self, sensors: MBoardSensors) -> LinearSensor | CurrentSensor | InclinometerAxis:
        """This channel's entry in a wiring (its reply byte and scaling)."""
        table = getattr(sensors, self.table)
        spec: LinearSensor | CurrentSensor | InclinometerAxis = (
            table if self.key is None else getattr(table, self.key)
        )
        return spec

    def value(self, reading: SensorReading) -> float:
        """This channel's value in ``reading`` (NaN when the body did not deliver it)."""
        value = getattr(reading, self.field)
        return float(value if self.index is None else value[self.index])


def _channels() -> tuple[SensorChannel, ...]:
    linear = [
        SensorChannel(f"{table}.{key}", table, key, table, i, "0..1")
        for table, keys in LINEAR_GROUPS
        for i, key in enumerate(keys)
    ]
    current = SensorChannel("current", "current", None, "current_a", None, "A")
    incl = [
        SensorChannel(f"inclinometer.{axis}", "inclinometer", axis, "inclinometer_deg", i, "deg")
        for i, axis in enumerate(INCLINOMETER_AXES)
    ]
    return (*linear, current, *incl)


SENSOR_CHANNELS: tuple[SensorChannel, ...] = _channels()
"""Every sensor channel, grouped as the SensorReading fields: foot contacts, ultrasonic, IR, light,
current, inclinometer."""
READING_FIELDS: tuple[str, ...] = tuple(dict.fromkeys(c.field for c in SENSOR_CHANNELS))
"""The SensorReading attributes the board delivers, in the order above."""
