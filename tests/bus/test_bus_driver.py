"""The bus driver over a real pty against the virtual bus (the simulator behind real bytes), per protocol:
torque on at the start and off at the finish, goals followed, present values decoded, and timeouts and
bad checksums as DriverFaults naming port, servo ID and step, survived on the next step."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from bus_helpers import PROTOCOLS, Served, leg_spec, served

from amosctl.drivers.base import DriverFault
from amosctl.drivers.mboard.virtual import FaultPlan
from amosctl.robot import TC, MotorCommand

pytestmark = pytest.mark.slow


def settle(s: Served, sync_writes: int) -> None:
    """Wait until the virtual bus has simulated ``sync_writes`` steps: a real servo takes a goal at once, the
    virtual one first computes the physics step, so a read sent at once could time out on that alone."""
    deadline = time.monotonic() + 5.0
    while s.bus.counts["sync_writes"] < sync_writes and time.monotonic() < deadline:
        time.sleep(0.0005)


def wave(k: int) -> np.ndarray:
    values = np.zeros(19)
    values[TC] = 0.5 * math.sin(k / 6.0)
    return values


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_the_driver_walks_the_joints_over_real_bytes(protocol: str) -> None:
    with served(leg_spec(protocol)) as s:
        driver = s.driver()
        driver.open()
        driver.start()
        ids = sorted(s.bus.tables)
        assert [on for _, on in s.bus.torque_events] == [True] * 18  # torque on for every servo at start
        assert sorted(i for i, _ in s.bus.torque_events) == ids
        errors = []
        for k in range(60):
            reading = driver.read()
            driver.write(MotorCommand(wave(k)))
            settle(s, k + 1)
            if k > 20:  # the servo follows its goal with a lag of a few steps
                errors.append(np.abs(reading.joint_angles[TC] - wave(k - 2)[TC]).max())
        assert np.median(errors) < 0.1, errors
        assert math.isnan(reading.joint_angles[18])  # BJ is not on this bus
        np.testing.assert_allclose(driver.voltage_v[:18], s.body.servo.supply_voltage_v, atol=0.05)
        assert np.isfinite(reading.current_a) and reading.current_a > 0
        assert np.abs(driver.load[6:12]).max() > 0.01  # the CTr joints carry the body
        driver.stop()
        driver.close()
        assert [on for _, on in s.bus.torque_events[18:]] == [False] * 18  # the finish: torque off
        assert s.bus.counts["sync_writes"] == 60


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_timeout_is_a_fault_naming_port_id_and_step_and_the_next_step_reads(protocol: str) -> None:
    with served(leg_spec(protocol), FaultPlan()) as s:
        driver = s.driver()
        driver.open()
        driver.start()
        driver.read()  # step 0
        s.bus.faults.mute_after = s.bus.counts["replies"] + 5  # the bus falls silent in step 1's read
        with pytest.raises(DriverFault) as exc:
            driver.read()
        message = str(exc.value)
        assert s.bus.path in message and "step 1" in message and "timeout" in message
        assert "servo id 6 (TL2)" in message  # five statuses came: the sixth servo is the one named
        s.bus.faults.mute_after = None
        reading = driver.read()  # step 2: the bus answers again, the step reads
        assert np.isfinite(reading.joint_angles[:18]).all()
        driver.close()


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_bad_checksum_is_a_fault_and_a_dropped_reply_is_survived(protocol: str) -> None:
    with served(
        leg_spec(protocol),
        FaultPlan(corrupt_p=0.02, drop_p=0.01, garbage_p=0.05, seed=3),
    ) as s:
        driver = s.driver()
        driver.open()
        driver.start()  # its pings and torque writes are retried past a fault
        faults, good = [], 0
        for k in range(80):
            try:
                driver.read()
                good += 1
            except DriverFault as exc:
                faults.append(str(exc))
            driver.write(MotorCommand(wave(k)))
            settle(s, k + 1)
        assert faults, "the fault dice gave no fault: the test would prove nothing"
        assert good >= 40  # each fault costs its step only
        assert all(s.bus.path in f and "servo id" in f and "step" in f for f in faults)
        assert any("checksum" in f or "corrupt" in f for f in faults), faults  # a bad checksum named as such
        driver.stop()
        driver.close()


def test_the_start_writes_the_bodys_compliance_slope_to_every_servo() -> None:
    spec = leg_spec("dynamixel1").model_copy(update={"compliance_slope": 128})
    with served(spec) as s:
        assert {bytes(t[28:30]) for t in s.bus.tables.values()} == {bytes([32, 32])}  # the factory's 32
        driver = s.driver()
        driver.open()
        driver.start()
        assert {bytes(t[28:30]) for t in s.bus.tables.values()} == {bytes([128, 128])}  # CW and CCW, all 18
        assert len(s.bus.tables) == 18
        driver.close()


def test_a_compliance_slope_on_a_servo_without_one_is_a_config_error_naming_the_field() -> None:
    from amosctl.drivers.bus.driver import BusDriver
    from amosctl.errors import ConfigError

    spec = leg_spec("dynamixel2").model_copy(update={"compliance_slope": 64})
    with pytest.raises(ConfigError) as exc:
        BusDriver(spec, "loop://", deg_per_unit=np.ones(19), offset_deg=np.zeros(19))
    assert exc.value.field == "bus.compliance_slope" and "XL430-W250" in str(exc.value)
