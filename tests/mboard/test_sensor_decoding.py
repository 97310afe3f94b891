"""Sensor replies over a real pty, decoded with the scalings: expectations computed here from the
original's formulas (docs/mboard.md#sensor-scaling and docs/mboard.md#current-and-inclinometer), not from
the code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from amosctl.drivers.mboard import MBoardDriver, load_mboard_config

LEGS = ["R1", "R2", "R3", "L1", "L2", "L3"]  # paper order; original R0, R1, R2, L0, L1, L2


def clip01(x: float) -> float:
    return min(1.0, max(0.0, x))


def zap25(raw: int) -> float:
    amps = (raw * 5 / 256 - 2.5) / 0.037
    return amps if abs(amps) <= 25.0 else math.nan  # beyond the sensor's rated +-25 A: flagged, NaN


def den_incl(raw: int) -> float:
    arg = (131 - raw) * math.pi / 180
    return math.asin(arg) * 180 / math.pi if abs(arg) <= 1 else math.nan


def expected_v2(raw: bytes) -> dict[str, list[float]]:
    x = {c: raw[c - 1] for c in range(1, 33)}  # channel numbers are 1-based
    fc = [
        (x[13] - 15) / 75,  # R0_fs
        (x[11] - 60) / 60,  # R1_fs
        (x[9] - 30) / 80,  # R2_fs
        (x[14] - 40) / 60,  # L0_fs
        (x[12] - 30) / 100,  # L1_fs
        (x[10] - 40) / 70,  # L2_fs
    ]
    # the original v2 rule: if either side < 132 both are (x - 132)/(1 - 132), else both 0; clip >= 0
    right, left = x[1], x[2]
    if right < 132 or left < 132:
        us = [max(0.0, (right - 132) / (1 - 132)), max(0.0, (left - 132) / (1 - 132))]
    else:
        us = [0.0, 0.0]
    ir = [(x[27] - 1) / 79, (x[28] - 5) / 50, (x[30] - 1) / 54]  # R0_irs, R1_irs, R2_irs
    ir += [(x[25] - 1) / 79, (x[26] - 1) / 79, (x[18] - 1) / 54]  # L0_irs, L1_irs, L2_irs
    light = [(x[32] - 1) / 249, (x[23] - 1) / 249, (x[15] - 1) / 249]
    return {
        "foot_contact": [clip01(v) for v in fc],
        "ultrasonic": [clip01(v) for v in us],
        "ir": [clip01(v) for v in ir],
        "light": [clip01(v) for v in light],
        "current_a": [zap25(x[29])],
        "inclinometer_roll_pitch": [den_incl(x[8]), den_incl(x[7])],
    }


def expected_v1(raw: bytes) -> dict[str, list[float]]:
    x = {c: raw[c - 1] for c in range(1, 33)}
    fc = [(x[10] - 7) / 200, (x[15] - 15) / 181, (x[17] - 20) / 180, (x[13] - 28) / 168, (x[16] - 27) / 168]
    fc.append((x[9] - 20) / 180)
    us = [(x[5] - 255) / (1 - 255), (x[3] - 255) / (1 - 255)]
    ir = [(x[c] - 1) / 79 for c in (22, 23, 18, 21, 20, 19)]
    light = [(x[11] - 1) / 249, (x[14] - 1) / 249, (x[12] - 1) / 249]
    return {
        "foot_contact": [clip01(v) for v in fc],
        "ultrasonic": [clip01(v) for v in us],
        "ir": [clip01(v) for v in ir],
        "light": [clip01(v) for v in light],
        "current_a": [zap25(x[27])],
    }


def frames(seed: int, n: int) -> list[bytes]:
    rng = np.random.default_rng(seed)
    out = [bytes([1] * 32), bytes([255] * 32), bytes([131] * 32), bytes(range(100, 132))]
    out += [rng.integers(0, 256, 32, dtype=np.uint8).tobytes() for _ in range(n)]
    return [f + b"\x00" for f in out]


def read_one(board, driver, frame: bytes):
    board.answer(frame)
    reading = driver.read()
    board.join()
    return reading


def assert_close(got, want, what: str) -> None:
    got = np.atleast_1d(np.asarray(got, dtype=float))
    want = np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    assert np.array_equal(np.isnan(got), np.isnan(want)), f"{what}: NaN pattern {got} vs {want}"
    ok = ~np.isnan(want)
    assert np.allclose(got[ok], want[ok], atol=1e-12), f"{what}: {got} vs {want}"


@pytest.mark.parametrize("revision", ["v1", "v2"])
def test_replies_decode_with_the_reference_scalings(board, revision: str) -> None:
    overrides = {"sensors": {"inclinometer": {"installed": True}}} if revision == "v2" else {}
    config = load_mboard_config(overrides, wiring=revision)
    expected = expected_v2 if revision == "v2" else expected_v1
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        for frame in frames(seed=5, n=25):
            r = read_one(board, driver, frame)
            want = expected(frame)
            assert_close(r.foot_contact, want["foot_contact"], "foot_contact")
            assert_close(r.ultrasonic, want["ultrasonic"], "ultrasonic")
            assert_close(r.ir, want["ir"], "ir")
            assert_close(r.light, want["light"], "light")
            assert_close(r.current_a, want["current_a"], "current")
            if revision == "v2":
                assert_close(r.inclinometer_deg, want["inclinometer_roll_pitch"], "inclinometer")
            else:
                assert np.isnan(r.inclinometer_deg).all()
            assert r.joint_angles is None  # the board reports no joint angles


def test_not_installed_inclinometer_reads_nan_and_implausible_bytes_are_flagged(board) -> None:
    config = load_mboard_config()  # shipped v2: inclinometer not installed
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        frame = bytearray([100] * 32 + [0])
        frame[29 - 1] = 250  # current (250*5/256 - 2.5)/0.037 = 64 A: beyond ZAP-25's range
        r = read_one(board, driver, bytes(frame))
        assert np.isnan(r.inclinometer_deg).all()
        assert math.isnan(r.current_a)
        assert driver.diagnostics()["flags"] == {"current": "out_of_range"}
        # a typical idle current, 2.5 A: raw = (2.5*0.037 + 2.5)*256/5 = 132.7 -> 133 reads 2.52 A
        frame[29 - 1] = 133
        r = read_one(board, driver, bytes(frame))
        assert r.current_a == pytest.approx((133 * 5 / 256 - 2.5) / 0.037)
        assert driver.diagnostics()["flags"] == {}


def test_valid_range_override_turns_a_foot_contact_to_nan(board) -> None:
    config = load_mboard_config({"sensors": {"foot_contact": {"R1": {"valid_min": 5, "valid_max": 250}}}})
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        frame = bytearray([100] * 32 + [0])
        frame[13 - 1] = 2  # R1 = original R0_fs on channel 13
        r = read_one(board, driver, bytes(frame))
        assert math.isnan(r.foot_contact[0])
        assert np.isfinite(r.foot_contact[1:]).all()
        assert driver.diagnostics()["flags"] == {"foot_contact.R1": "out_of_range"}


def test_a_frozen_foot_sensor_is_flagged_stuck_but_kept(board) -> None:
    config = load_mboard_config({"sensors": {"foot_contact": {"L2": {"stuck_steps": 3}}}})
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        flags = []
        for k in range(5):
            frame = bytearray([60 + k] * 32 + [0])  # every channel changes ...
            frame[12 - 1] = 77  # ... except L2 (original L1_fs, channel 12)
            r = read_one(board, driver, bytes(frame))
            flags.append(driver.diagnostics()["flags"].get("foot_contact.L2"))
            assert r.foot_contact[4] == pytest.approx((77 - 30) / 100)
    assert flags == [None, None, "stuck", "stuck", "stuck"]
