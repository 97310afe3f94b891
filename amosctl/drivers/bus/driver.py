"""A hexapod on a serial servo bus (Dynamixel Protocol 1.0/2.0, Feetech STS/SCS) behind the driver contract.

Per step the loop calls :meth:`BusDriver.read` - one block read per servo of present position, load
(or current) and voltage: a SYNC READ on Protocol 2.0 and Feetech, one READ per servo on Protocol 1.0,
which has none - and then :meth:`BusDriver.write` - one SYNC WRITE of every goal position. The conversion
is the body's: the controller's normalised value m -> degrees by the body's joint map
(``deg = deg_per_unit * m + offset_deg``) -> ticks by the ``[bus]`` section's ``zero_tick`` and
``direction`` and the model's ticks per degree, clipped to the servo's tick range (docs/buses.md).

``start()`` pings every configured ID (a missing servo or a wrong model is a DriverError naming them all),
switches torque on and reads once. The loop parks the legs (its park pose, eased over
``safety.park_time_s``), then ``stop()`` switches torque off: the finish of a bus body. ``close()`` without
``stop()`` (a failed run) leaves the servos holding their last goal, torque on, as the MBoard does.

A failed read (no status packet within ``timeout_ms``, a bad checksum) raises a DriverFault naming the
port, the servo ID, its motor and the step; how many in a row end the run is the loop's
``loop.fault_limit``, the same limit as for every body. A port that fails is a DriverError at once.

Foot contact: with the estimator of a body whose ``sensors.foot_contact`` is ``load``
(:func:`~amosctl.drivers.load_contact.contact_estimator`) from the servos' signed loads and joint angles,
the same sensor model as the simulator's; else NaN. ``current_a`` is the
sum over the servos of the measured present current where the model has one, else estimated as
|load| x the model's stall current; NaN where the model has neither.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from amosctl.body.bus import BusSpec
from amosctl.drivers.base import Driver, DriverError, DriverFault, DriverInfo
from amosctl.drivers.bus.links import BusError, BusLink, open_link
from amosctl.drivers.bus.models import ServoModel, model_by_number, servo_model
from amosctl.drivers.mboard.wiring import check_port
from amosctl.robot import DEFAULT_STEP_S, MOTOR_NAMES, N_MOTORS, MotorCommand, SensorReading

if TYPE_CHECKING:
    from amosctl.drivers.load_contact import LegForceContactEstimator, LoadContactEstimator

T = TypeVar("T")

SETUP_TRIES = 3
"""Attempts of an idempotent setup transaction (a ping, a torque write) before it counts as failed: one
garbled status on a noisy bus must not stop a start or leave torque on at the finish."""

DRIVER_PROTOCOLS = {"dynamixel": ("dynamixel1", "dynamixel2"), "feetech": ("feetech",)}
"""Which ``[bus] protocol`` each ``--driver`` speaks."""

ERROR_BITS_P1 = {1: "input_voltage", 2: "angle_limit", 4: "overheating", 8: "range", 16: "checksum",
                 32: "overload", 64: "instruction"}  # fmt: skip
"""Protocol 1.0 / Feetech status error bits (ROBOTIS e-Manual, Protocol 1.0, Status Packet)."""


def _tries(call: Callable[[], T]) -> T:
    """``call()``, again up to :data:`SETUP_TRIES` times while it fails with a timeout or bad checksum."""
    for attempt in range(SETUP_TRIES):
        try:
            return call()
        except BusError as exc:
            if exc.kind == "port" or attempt == SETUP_TRIES - 1:
                raise
    raise AssertionError("unreachable")


def error_names(protocol: str, error: int) -> str:
    """The servo error byte as words (Protocol 2.0: bit 7 is the hardware alert, the rest a number)."""
    if protocol == "dynamixel2":
        parts = ["hardware_alert"] if error & 0x80 else []
        if error & 0x7F:
            parts.append(f"error_{error & 0x7F}")
        return ",".join(parts)
    return ",".join(name for bit, name in ERROR_BITS_P1.items() if error & bit) or f"error_{error}"


class BusDriver(Driver):
    """The body's servos on one bus. ``deg_per_unit``/``offset_deg`` are the body's (19,) joint map."""

    def __init__(
        self,
        spec: BusSpec,
        port: str,
        *,
        deg_per_unit: np.ndarray,
        offset_deg: np.ndarray,
        driver: str | None = None,
        step_s: float = DEFAULT_STEP_S,
        contact: LoadContactEstimator | LegForceContactEstimator | None = None,
        allow_port_url: bool = False,
    ) -> None:
        self.spec = spec
        self.name = driver or ("feetech" if spec.protocol == "feetech" else "dynamixel")
        if spec.protocol not in DRIVER_PROTOCOLS.get(self.name, ()):
            allowed = ", ".join(DRIVER_PROTOCOLS.get(self.name, ("?",)))
            from amosctl.errors import ConfigError

            raise ConfigError(
                f"the {self.name} driver does not speak {spec.protocol}",
                field="bus.protocol",
                allowed=allowed,
            )
        self.port = check_port(port, allow_port_url, "--port")
        self.model: ServoModel = servo_model(spec.servo_model, spec.protocol)
        if spec.compliance_slope is not None and not self.model.compliance_slope_addrs:
            from amosctl.errors import ConfigError

            raise ConfigError(
                f"the {spec.servo_model} has no compliance slope to set",
                field="bus.compliance_slope",
                allowed="unset (its stiffness is set another way), or a model with one (AX-12A, AX-18A)",
            )
        self.step_s = step_s
        self.contact = contact
        self._motors = spec.motor_indices()
        self._ids = spec.ids()
        self._names = {spec.servos[MOTOR_NAMES[i]].id: MOTOR_NAMES[i] for i in self._motors}
        self._dir = np.array([spec.servos[MOTOR_NAMES[i]].direction for i in self._motors], dtype=float)
        self._zero = np.array([spec.servos[MOTOR_NAMES[i]].zero_tick for i in self._motors], dtype=float)
        self._deg_per_unit = np.asarray(deg_per_unit, dtype=float)[self._motors]
        self._offset = np.asarray(offset_deg, dtype=float)[self._motors]
        self._link: BusLink | None = None
        self._torque = False
        self._step = -1
        self._t0 = 0.0
        self._good = self._failed = 0
        self._last_good: int | None = None
        self._last_error: str | None = None
        self._last_goal: dict[int, bytes] | None = None
        self.load = np.full(N_MOTORS, np.nan)
        """(19,) the last read's signed load per motor, fraction of max torque, + = the controller's +."""
        self.voltage_v = np.full(N_MOTORS, np.nan)
        """(19,) the last read's supply voltage at each servo (V)."""
        self.ticks = np.full(N_MOTORS, np.nan)
        """(19,) the last read's raw present positions (ticks)."""

    # ----------------------------------------------------------------- contract

    @property
    def info(self) -> DriverInfo:
        return DriverInfo(
            name=self.name,
            step_s=self.step_s,
            realtime=True,
            description=f"{self.spec.servo_model} ({self.spec.protocol}) on {self.port}",
        )

    def open(self) -> None:
        if self._link is not None:
            return
        try:
            self._link = open_link(self.spec.protocol, self.port, self.spec.baud, self.spec.timeout_ms)
        except BusError as exc:
            raise DriverError(
                f"cannot open the servo bus on {self.port}: {exc.detail}. Check the device exists "
                "(`amosctl find-port`) and that you may use it (on Linux: the dialout group)."
            ) from None
        self._t0 = time.monotonic()

    def start(self) -> None:
        """Ping every servo, check its model, torque on, first read (a DriverError naming what is wrong)."""
        link = self._require_open()
        missing, wrong = [], []
        for servo_id in self._ids:
            try:
                number = _tries(partial(link.ping, servo_id))
            except BusError as exc:
                missing.append(f"{servo_id} ({self._names[servo_id]}: {exc.kind})")
                continue
            if number != self.model.model_number:
                found = model_by_number(self.spec.protocol, number)
                wrong.append(f"{servo_id} is {found.name if found else f'model {number}'}")
        if missing or wrong:
            what = "; ".join(
                [f"no answer from id {', '.join(missing)}"] * bool(missing)
                + [f"not {self.spec.servo_model}: {', '.join(wrong)}"] * bool(wrong)
            )
            raise DriverError(
                f"the servo bus on {self.port} ({self.spec.protocol}, {self.spec.baud} bit/s): {what}. Check "
                "the power, the cable, the IDs and the baud rate (`amosctl bus-scan`)."
            )
        self._set_compliance()
        self._set_torque(True)
        self._step = -2
        try:
            self.read()
        except DriverFault as exc:
            raise DriverError(f"the servo bus did not answer the first read: {exc.message}") from None

    def read(self) -> SensorReading:
        link = self._require_open()
        self._step += 1
        start, length = self.model.block
        try:
            blocks = link.read_block(self._ids, start, length)
        except BusError as exc:
            return self._fail(exc)
        self._decode(blocks)
        self._good += 1
        self._last_good = self._step
        angles = np.full(N_MOTORS, np.nan)
        deg = (self.ticks[self._motors] - self._zero) * self._dir / self.model.ticks_per_deg
        angles[self._motors] = (deg - self._offset) / self._deg_per_unit
        contact = np.full(6, np.nan)
        if self.contact is not None:
            joint_deg = np.full(N_MOTORS, np.nan)
            joint_deg[self._motors] = deg
            contact = self.contact.update_motors(self.load, joint_deg)
        return SensorReading(
            t=time.monotonic() - self._t0,
            foot_contact=contact,
            current_a=self._current(blocks),
            joint_angles=angles,
        )

    def write(self, command: MotorCommand) -> None:
        link = self._require_open()
        values = np.asarray(command.values, dtype=float)
        bad = [MOTOR_NAMES[i] for i in self._motors if not np.isfinite(values[i])]
        if bad:
            raise DriverError(f"non-finite motor command for {', '.join(bad)}: refusing to send it")
        goal = self.goal_ticks(values)
        n = self.model.position_bytes
        data = {sid: self.model.word(int(t), n) for sid, t in zip(self._ids, goal, strict=True)}
        try:
            link.sync_write(self.model.goal_position_addr, n, data)
        except BusError as exc:
            raise self._lost(exc) from None
        self._last_goal = data

    def stop(self) -> None:
        """The legs are parked (the loop did it): torque off, the bus body's finish."""
        if self._link is not None and self._torque:
            self._set_torque(False)

    def close(self) -> None:
        link, self._link = self._link, None
        if link is not None:
            link.close()

    def diagnostics(self) -> dict[str, Any]:
        flags = {
            f"servo.{self._names.get(sid, sid)}": error_names(self.spec.protocol, err)
            for sid, err in (self._link.servo_errors if self._link else {}).items()
        }
        return {
            "port": self.port,
            "protocol": self.spec.protocol,
            "servo_model": self.spec.servo_model,
            "steps": self._step + 1,
            "good_steps": self._good,
            "failed_steps": self._failed,
            "last_good_step": self._last_good,
            "torque": self._torque,
            "transactions": self._link.transactions if self._link else None,
            "last_error": self._last_error,
            "flags": flags,
        }

    # ----------------------------------------------------------------- conversions

    def goal_ticks(self, values: np.ndarray) -> np.ndarray:
        """(n,) goal ticks of the bus's motors for 19 motor values: m -> deg -> ticks, clipped."""
        m = np.clip(np.asarray(values, dtype=float)[self._motors], -1.0, 1.0)
        deg = self._deg_per_unit * m + self._offset
        ticks = self._zero + self._dir * deg * self.model.ticks_per_deg
        return np.clip(np.rint(ticks), 0, self.model.max_tick)

    def _decode(self, blocks: dict[int, bytes]) -> None:
        model, n = self.model, self.model.position_bytes
        for k, sid in enumerate(self._ids):
            block = blocks[sid]
            motor = self._motors[k]
            self.ticks[motor] = model.field(block, model.present_position_addr, n, signed=n == 4)
            raw_load = model.field(block, model.present_load_addr, 2)
            self.load[motor] = model.load_fraction(raw_load) * self._dir[k]
            self.voltage_v[motor] = model.field(block, model.present_voltage_addr, model.voltage_bytes) / 10.0

    def _current(self, blocks: dict[int, bytes]) -> float:
        model = self.model
        if model.present_current_addr is not None:
            raw = [model.field(blocks[sid], model.present_current_addr, 2) for sid in self._ids]
            return float(sum(model.current_from_raw(r) for r in raw))
        if model.stall_current_a is not None:
            return float(np.nansum(np.abs(self.load[self._motors])) * model.stall_current_a)
        return float("nan")

    # ----------------------------------------------------------------- internals

    def _require_open(self) -> BusLink:
        if self._link is None:
            raise DriverError(f"the servo bus on {self.port} is not open (call open() first)")
        return self._link

    def _set_compliance(self) -> None:
        """Write the body's compliance slope (``[bus] compliance_slope``) to every servo: the stiffness the
        simulated body's kp models is then the real servos' too (docs/buses.md#compliance)."""
        slope = self.spec.compliance_slope
        if slope is None:
            return
        link = self._require_open()
        for sid in self._ids:
            for address in self.model.compliance_slope_addrs:
                try:
                    _tries(partial(link.write, sid, address, bytes([slope])))
                except BusError as exc:
                    raise DriverError(
                        f"servo bus on {self.port}: setting compliance slope {slope} (address {address}) "
                        f"failed for id {sid} ({self._names[sid]}): {exc.detail}"
                    ) from None

    def _set_torque(self, on: bool) -> None:
        link = self._require_open()
        for sid in self._ids:
            try:
                _tries(partial(link.write, sid, self.model.torque_enable_addr, bytes([int(on)])))
            except BusError as exc:
                raise DriverError(
                    f"servo bus on {self.port}: torque {'on' if on else 'off'} failed for id {sid} "
                    f"({self._names[sid]}): {exc.detail}"
                ) from None
        self._torque = on

    def _fail(self, exc: BusError) -> SensorReading:
        if exc.kind == "port":
            raise self._lost(exc)
        self._failed += 1
        sid = exc.servo_id
        who = f"servo id {sid} ({self._names.get(sid, '?') if sid is not None else '?'})"
        last = {None: "none", -1: "the first read"}.get(self._last_good, self._last_good)
        message = (
            f"{self.spec.protocol} bus on {self.port}, step {self._step}, {who}: {exc.detail} "
            f"({exc.kind}); last good step {last}. Check the cable, the servo's power and the baud rate "
            f"({self.spec.baud})."
        )
        self._last_error = message
        raise DriverFault(message)

    def _lost(self, exc: BusError) -> DriverError:
        message = f"lost the servo bus on {self.port} at step {self._step}: {exc.detail}"
        self._last_error = message
        link, self._link = self._link, None
        if link is not None:
            link.close()
        return DriverError(message)
