"""The virtual servo bus: a pseudo-terminal answering Dynamixel 1.0/2.0 or Feetech packets from a simulated
body.

Every servo of the body's ``[bus]`` section is emulated with its own control table (model number,
firmware, torque enable, goal and present position, present load/current and voltage at the model's
addresses, :mod:`.models`). Instruction packets are decoded with :mod:`.packets`, status packets encoded
with it, so the driver goes through the real bytes. Each SYNC WRITE of goal positions turns the goals into
a motor command (ticks -> degrees by the servos' *true* zero ticks and directions -> the body's joint map
-> normalised values) and advances the body one control step; the present registers are then refreshed
from the body (position from its joint angles, load from its actuator torques, voltage from the supply).

The true zero ticks and directions default to the ``[bus]`` section's; ``truth`` may plant others (a servo
horn mounted one spline off, a servo mounted the other way round), which ``calibrate-joints`` must recover.
A servo whose torque is off is limp in the simulation. The pty, serve loop and faults are the virtual
MBoard's (:class:`~amosctl.drivers.pty_device.PtyDevice`, :class:`~amosctl.drivers.pty_device.FaultPlan`):
dropped, garbage-prefixed, corrupted or late status packets, silence after N replies, a port closed after
N sync writes, and wire-time pacing.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from amosctl.body.bus import BusSpec
from amosctl.drivers.base import DriverError
from amosctl.drivers.bus.models import ServoModel, servo_model
from amosctl.drivers.bus.packets import (
    BROADCAST_ID,
    PING,
    READ,
    SYNC_READ,
    SYNC_WRITE,
    WRITE,
    Packet,
    PacketReader,
    encode,
    packet_len,
    split_addr_len,
    split_write,
)
from amosctl.drivers.pty_device import Body, FaultPlan, PtyDevice
from amosctl.robot import MOTOR_NAMES, N_MOTORS, JointFault, MotorCommand

TABLE_BYTES = 256
"""Size of each emulated control table (covers every address of the supported models)."""
FIRMWARE = 42
"""Firmware version the virtual servos report."""


def sim_joint_load(body: Any) -> np.ndarray:
    """(19,) each joint's actuator torque as a signed fraction of its limit, + = the controller's + sense.

    Uses the body's own ``joint_load()`` where it has one, else the MuJoCo simulator's actuator forces."""
    own = getattr(body, "joint_load", None)
    if callable(own):
        return np.asarray(own(), dtype=float)
    m, d = getattr(body, "m", None), getattr(body, "d", None)
    if m is None or d is None:
        return np.zeros(N_MOTORS)
    from amosctl.drivers.sim.body import NAMES

    out = np.zeros(N_MOTORS)
    for i in range(N_MOTORS):
        try:
            act = m.actuator(NAMES.joint(i)).id
        except KeyError:  # a motor the body does not have (BJ without a backbone)
            continue
        limit = float(np.abs(m.actuator_forcerange[act]).max())
        out[i] = float(d.actuator_force[act]) / limit if limit > 0 else 0.0
    return out


class VirtualServoBus(PtyDevice):
    """A pty that behaves as the servo bus of ``body``: :meth:`open`, :meth:`serve`, :meth:`close`."""

    def __init__(
        self,
        body: Body,
        spec: BusSpec,
        *,
        deg_per_unit: np.ndarray,
        offset_deg: np.ndarray,
        faults: FaultPlan | None = None,
        truth: dict[str, tuple[int, int]] | None = None,
        supply_voltage_v: float,
    ) -> None:
        """``truth``: motor name -> (zero_tick, direction) of the emulated hardware (default: the spec's);
        ``supply_voltage_v`` the body's servo supply, what the servos report as their voltage."""
        super().__init__(body, faults, spec.baud)
        self.spec = spec
        self.model: ServoModel = servo_model(spec.servo_model, spec.protocol)
        self.supply_voltage_v = supply_voltage_v
        self._deg_per_unit = np.asarray(deg_per_unit, dtype=float)
        self._offset = np.asarray(offset_deg, dtype=float)
        self._reader = PacketReader(spec.protocol)
        truth = truth or {}
        self.motor_of: dict[int, int] = {}
        self.zero: dict[int, int] = {}
        self.direction: dict[int, int] = {}
        self.tables: dict[int, bytearray] = {}
        for name, entry in spec.servos.items():
            zero, direction = truth.get(name, (entry.zero_tick, entry.direction))
            self.motor_of[entry.id] = MOTOR_NAMES.index(name)
            self.zero[entry.id], self.direction[entry.id] = zero, direction
            self.tables[entry.id] = self._new_table()
        self.torque = dict.fromkeys(self.tables, False)
        self._limp: set[int] = set()
        self.counts = dict.fromkeys(
            (
                "instructions",
                "replies",
                "dropped",
                "garbage",
                "corrupted",
                "delayed",
                "sync_writes",
                "bad_packets",
            ),
            0,
        )
        self.torque_events: list[tuple[int, bool]] = []
        """(servo id, on) of every torque-enable write, in order (on at the start, off at the finish)."""

    # ----------------------------------------------------------------- lifecycle

    def _new_table(self) -> bytearray:
        m = self.model
        table = bytearray(TABLE_BYTES)
        table[m.model_number_addr : m.model_number_addr + 2] = m.word(m.model_number, 2)
        table[m.firmware_addr] = FIRMWARE
        for address in m.compliance_slope_addrs:  # as it leaves the factory, until a driver sets it
            table[address] = m.compliance_slope_factory or 0
        return table

    def open(self) -> str:
        """Create the pty and fill the present registers from the body; return the device path."""
        super().open()
        self._refresh()
        m = self.model
        n = m.position_bytes
        for table in self.tables.values():  # goal = present, as a servo powers up
            table[m.goal_position_addr : m.goal_position_addr + n] = table[
                m.present_position_addr : m.present_position_addr + n
            ]
        return self.path

    def summary(self) -> dict[str, Any]:
        """What happened, for the JSON ``bus-sim`` prints on exit."""
        return {
            "port": self.path,
            "protocol": self.spec.protocol,
            "servo_model": self.spec.servo_model,
            "servos": len(self.tables),
            **self.counts,
            "bytes_skipped": self._reader.skipped,
            "torque_on": sorted(sid for sid, on in self.torque.items() if on),
            "closed_by_fault": self.closed_by_fault,
            "error": self.error,
            **self._travel(),
        }

    # ----------------------------------------------------------------- the servos

    def _feed(self, data: bytes) -> bool:
        return all(self._handle(packet) for packet in self._reader.feed(data))

    def _refresh(self) -> None:
        """Present position, load, current and voltage of every servo from the body's state now."""
        m = self.model
        reading = self.body.read()
        angles = reading.joint_angles if reading.joint_angles is not None else np.zeros(N_MOTORS)
        load = sim_joint_load(self.body)
        for sid, table in self.tables.items():
            motor, zero, direction = self.motor_of[sid], self.zero[sid], self.direction[sid]
            deg = self._deg_per_unit[motor] * angles[motor] + self._offset[motor]
            tick = int(np.clip(round(zero + direction * deg * m.ticks_per_deg), 0, m.max_tick))
            n = m.position_bytes
            table[m.present_position_addr : m.present_position_addr + n] = m.word(tick, n)
            raw_load = m.load_word(float(load[motor]) * direction)
            table[m.present_load_addr : m.present_load_addr + 2] = m.word(raw_load, 2)
            volts = int(round(self.supply_voltage_v * 10))
            table[m.present_voltage_addr : m.present_voltage_addr + m.voltage_bytes] = m.word(
                volts, m.voltage_bytes
            )
            if m.present_current_addr is not None:  # emulated: the stall current at full load (else 1 A)
                current = abs(float(load[motor])) * (m.stall_current_a or 1.0)
                table[m.present_current_addr : m.present_current_addr + 2] = m.word(
                    m.current_word(current), 2
                )

    def _step(self) -> None:
        """One control step of the body with the goals now in the tables; then refresh the present values."""
        m = self.model
        values = np.zeros(N_MOTORS)
        for sid, table in self.tables.items():
            motor = self.motor_of[sid]
            tick = m.unword(bytes(table[m.goal_position_addr : m.goal_position_addr + m.position_bytes]))
            deg = (tick - self.zero[sid]) * self.direction[sid] / m.ticks_per_deg
            values[motor] = (deg - self._offset[motor]) / self._deg_per_unit[motor]
        self._apply_torque()
        self.body.write(MotorCommand(np.clip(values, -1.0, 1.0)))
        self._refresh()

    def _apply_torque(self) -> None:
        set_fault = getattr(self.body, "set_joint_fault", None)
        if not callable(set_fault):
            return
        for sid, on in self.torque.items():
            motor = self.motor_of[sid]
            if not on and motor not in self._limp:
                set_fault(motor, JointFault.LIMP)
                self._limp.add(motor)
            elif on and motor in self._limp:
                set_fault(motor, JointFault.NORMAL)
                self._limp.discard(motor)

    def _handle(self, packet: Packet) -> bool:
        """Act on one instruction packet; False when the bus must stop (closed by a fault, body failed)."""
        protocol = self.spec.protocol
        if not packet.ok:
            self.counts["bad_packets"] += 1
            return True
        if packet.status:
            return True
        self.counts["instructions"] += 1
        self._wait_wire(packet_len(protocol, len(packet.params)))
        try:
            if packet.code == SYNC_WRITE and packet.id == BROADCAST_ID:
                return self._sync_write(packet)
            if packet.code == SYNC_READ and packet.id == BROADCAST_ID and protocol != "dynamixel1":
                parsed = split_addr_len(protocol, packet.params)
                if parsed is not None:
                    address, length, ids = parsed
                    for sid in ids:
                        if sid in self.tables:
                            self._reply(sid, bytes(self.tables[sid][address : address + length]))
                return True
            if packet.id not in self.tables:
                return True
            table = self.tables[packet.id]
            if packet.code == PING:
                m = self.model
                extra = m.word(m.model_number, 2) + bytes([FIRMWARE]) if protocol == "dynamixel2" else b""
                self._reply(packet.id, extra)
            elif packet.code == READ:
                parsed = split_addr_len(protocol, packet.params)
                if parsed is not None:
                    address, length, _ = parsed
                    self._reply(packet.id, bytes(table[address : address + length]))
            elif packet.code == WRITE:
                parsed_w = split_write(protocol, packet.params)
                if parsed_w is not None:
                    address, data = parsed_w
                    table[address : address + len(data)] = data
                    if address == self.model.torque_enable_addr and data:
                        self.torque[packet.id] = bool(data[0])
                        self.torque_events.append((packet.id, bool(data[0])))
                    self._reply(packet.id, b"")
        except DriverError as exc:
            return self._fail(exc)
        return True

    def _sync_write(self, packet: Packet) -> bool:
        parsed = split_addr_len(self.spec.protocol, packet.params)
        if parsed is None:
            return True
        address, length, rest = parsed
        for k in range(0, len(rest) - length, length + 1):
            sid = rest[k]
            if sid in self.tables:
                self.tables[sid][address : address + length] = rest[k + 1 : k + 1 + length]
        try:
            self._step()
        except DriverError as exc:
            return self._fail(exc)
        self.counts["sync_writes"] += 1
        return not self._closes_after(self.counts["sync_writes"])

    def _reply(self, sid: int, params: bytes) -> None:
        f, rng = self.faults, self._rng
        if self._drops():
            return
        packet = bytearray(encode(self.spec.protocol, sid, 0, params, status=True))
        if f.corrupt_p and rng.random() < f.corrupt_p:
            at = int(rng.integers(2, len(packet)))
            packet[at] ^= int(rng.integers(1, 256))
            self.counts["corrupted"] += 1
        self._send(bytes(packet), self.model.return_delay_us * 1e-6)
