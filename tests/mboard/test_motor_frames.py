"""Motor frames over a real pty: for every joint of the v1 and v2 wirings, the byte the driver sends at
m = -1, 0 and +1, against values computed here from the original's tables (docs/mboard.md#motor-channels),
not from the code."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.drivers.mboard import MBoardCodec, MBoardDriver, load_mboard_config
from amosctl.robot import MOTOR_NAMES, MotorCommand

# motor -> (channel, byte at m = -1, byte at m = +1), copied from docs/mboard.md#motor-channels.
V2 = {
    "TR0": (22, 243, 6), "TR1": (26, 243, 6), "TR2": (12, 243, 6),
    "TL0": (21, 9, 243), "TL1": (29, 9, 243), "TL2": (11, 9, 243),
    "CR0": (23, 6, 250), "CR1": (30, 250, 6), "CR2": (13, 250, 6),
    "CL0": (19, 250, 6), "CL1": (28, 6, 250), "CL2": (9, 6, 250),
    "FR0": (24, 180, 10), "FR1": (25, 61, 241), "FR2": (14, 60, 243),
    "FL0": (20, 75, 245), "FL1": (27, 186, 7), "FL2": (10, 189, 6),
    "BJ": (1, 250, 1),
}  # fmt: skip
V1 = {
    "TR0": (23, 145, 5), "TR1": (11, 195, 45), "TR2": (29, 200, 40),
    "TL0": (21, 70, 225), "TL1": (12, 55, 210), "TL2": (31, 45, 210),
    "CR0": (19, 220, 1), "CR1": (10, 250, 30), "CR2": (27, 225, 5),
    "CL0": (20, 15, 225), "CL1": (14, 10, 243), "CL2": (32, 10, 230),
    "FR0": (2, 25, 230), "FR1": (9, 1, 210), "FR2": (28, 5, 210),
    "FL0": (24, 250, 30), "FL1": (13, 230, 15), "FL2": (30, 240, 20),
    "BJ": (22, 250, 1),
}  # fmt: skip
TABLES = {"v1": V1, "v2": V2}


def expected_byte(motor: str, m: float, lo: int, hi: int) -> int:
    """The original setMotors: CTr gets -0.1 and is clipped, then (int)(((m+1)/2)*(max-min)+min)."""
    if motor.startswith("C"):
        m = min(1.0, max(-1.0, m - 0.1))
    return int(((m + 1) / 2) * (hi - lo) + lo)


def test_a_few_bytes_worked_by_hand() -> None:
    # v2 TR0 at m = 0: 0.5 * (6 - 243) + 243 = 124.5 -> 124; CR0 at m = +1: CTr 0.9 -> 0.95 * 244 + 6
    # = 237.8 -> 237; CR0 at m = -1: -1.1 clips to -1 -> 6; BJ at 0: 0.5 * (1 - 250) + 250 = 125.5 -> 125.
    assert expected_byte("TR0", 0.0, 243, 6) == 124
    assert expected_byte("CR0", 1.0, 6, 250) == 237
    assert expected_byte("CR0", -1.0, 6, 250) == 6
    assert expected_byte("BJ", 0.0, 250, 1) == 125


@pytest.mark.parametrize("revision", ["v1", "v2"])
@pytest.mark.parametrize("m", [-1.0, 0.0, 1.0])
def test_every_joint_byte_over_a_pty(board, revision: str, m: float) -> None:
    table = TABLES[revision]
    config = load_mboard_config({"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0}, wiring=revision)
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        driver.write(MotorCommand(np.full(19, m)))
        frame = board.read(34)
    assert frame[0] == 0x01 and frame[33] == 0x00
    used = {}
    for motor, (channel, lo, hi) in table.items():
        used[channel] = motor
        assert frame[channel] == expected_byte(motor, m, lo, hi), f"{revision} {motor} at m={m}"
    for channel in range(1, 33):
        if channel not in used:
            assert frame[channel] == 128, f"unused channel {channel}"


@pytest.mark.parametrize("revision", ["v1", "v2"])
def test_one_joint_moves_only_its_own_channel(board, revision: str) -> None:
    table = TABLES[revision]
    config = load_mboard_config({"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0}, wiring=revision)
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        for i, motor in enumerate(MOTOR_NAMES):
            values = np.zeros(19)
            values[i] = 1.0
            driver.write(MotorCommand(values))
            frame = board.read(34)
            for other, (channel, lo, hi) in table.items():
                want = expected_byte(other, 1.0 if other == motor else 0.0, lo, hi)
                assert frame[channel] == want, f"{motor}=+1: {other} on ch{channel}"


def test_out_of_range_values_are_clipped_at_the_edge(board) -> None:
    config = load_mboard_config({"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0})
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        driver.write(MotorCommand(np.full(19, 3.0)))
        high = board.read(34)
        driver.write(MotorCommand(np.full(19, -3.0)))
        low = board.read(34)
    for motor, (channel, lo, hi) in V2.items():
        assert high[channel] == expected_byte(motor, 1.0, lo, hi)
        assert low[channel] == expected_byte(motor, -1.0, lo, hi)


def test_non_finite_command_is_refused_not_sent(board) -> None:
    from amosctl.drivers.base import DriverError

    config = load_mboard_config({"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0})
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        values = np.zeros(19)
        values[7] = math.nan
        with pytest.raises(DriverError, match="CR1"):
            driver.write(MotorCommand(values))


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(
    revision=st.sampled_from(["v1", "v2"]),
    values=st.lists(st.floats(-1.0, 1.0), min_size=19, max_size=19),
)
def test_board_side_decoding_is_within_half_a_byte_step(revision: str, values: list[float]) -> None:
    """The virtual board's inverse recovers the command to within half a byte step (the CTr offset's
    clipping below -0.9 aside)."""
    codec = MBoardCodec(load_mboard_config(wiring=revision))
    m = np.array(values)
    decoded = codec.decode_motors(codec.encode_motors(m))
    for i, motor in enumerate(MOTOR_NAMES):
        _, lo, hi = TABLES[revision][motor]
        target = max(m[i], -0.9) if motor.startswith("C") else m[i]
        step = 2.0 / abs(hi - lo)
        assert abs(decoded[i] - target) <= step / 2 + 1e-9, motor
