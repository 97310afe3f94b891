"""The virtual MBoard (a real pty, served in a thread) with the stand-in body, against the real driver:
the sensor stream arrives within the 8-bit quantisation, motor frames reach the body, and each
injected fault produces the driver behaviour it should."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from amosctl.drivers.base import DriverFault
from amosctl.drivers.mboard import FaultPlan, MBoardDriver, MBoardLinkLost, VirtualMBoard, load_mboard_config
from amosctl.robot import MotorCommand

FAST = {"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0, "reply_timeout_s": 0.03}
WITH_INCL = {"sensors": {"inclinometer": {"installed": True}}}


@contextmanager
def serving(body, faults: FaultPlan | None = None, wiring: str = "v2") -> Iterator[VirtualMBoard]:
    config = load_mboard_config(WITH_INCL, wiring=wiring)
    replies: list[tuple[int, object, bytes | None]] = []
    board = VirtualMBoard(body, config, faults, on_reply=lambda i, r, f: replies.append((i, r, f)))
    board.replies = replies  # type: ignore[attr-defined]
    board.open()
    stop = threading.Event()
    thread = threading.Thread(target=board.serve, args=(stop.is_set, 0.01), daemon=True)
    thread.start()
    try:
        yield board
    finally:
        stop.set()
        thread.join(timeout=3)
        board.close()


def tripod(k: int, lift: float = 1.0) -> np.ndarray:
    """Open-loop tripod: legs 0, 2, 4 against 1, 3, 5; CTr up while the TC swings forward (lift = -1:
    while it swings back, which walks backward)."""
    values = np.zeros(19)
    for leg in range(6):
        p = 2 * np.pi * k / 27 + (0.0 if leg in (0, 2, 4) else np.pi)
        values[leg] = 0.4 * np.sin(p)
        values[6 + leg] = 0.6 * max(0.0, lift * np.cos(p))
    return values


@pytest.mark.parametrize("wiring", ["v1", "v2"])
def test_sensors_arrive_within_quantisation_and_motors_reach_the_body(standin_body, wiring: str) -> None:
    with serving(standin_body, wiring=wiring) as board:
        config = load_mboard_config({**FAST, **WITH_INCL}, wiring=wiring)
        with MBoardDriver(config, port=board.path) as driver:
            driver.open()
            readings, sent = [], []
            for k in range(60):
                readings.append(driver.read())
                sent.append(tripod(k))
                driver.write(MotorCommand(sent[-1]))
        replies = board.replies
    assert len(replies) == 60
    # 60 commands plus the park frame (the last one repeated on close)
    assert len(standin_body.commands) == 61
    for want, got in zip(sent, standin_body.commands, strict=False):
        ctr_target = np.maximum(want[6:12], -0.9)
        assert np.allclose(got[6:12], ctr_target, atol=2.0 / 200)  # within a byte step of every table
        assert np.allclose(got[:6], want[:6], atol=2.0 / 130)
    fc_span = {"v2": [75, 60, 80, 60, 100, 70], "v1": [200, 181, 180, 168, 168, 180]}[wiring]
    for (_, truth, frame), got in zip(replies, readings, strict=True):
        assert frame is not None
        assert np.all(np.abs(got.foot_contact - truth.foot_contact) <= 0.5 / np.array(fc_span) + 1e-9)
        assert np.all(np.abs(got.light - truth.light) <= 0.5 / 249 + 1e-9)
        current_step = 5 / 256 / 0.037  # one count of the ZAP-25 formula, in amperes
        assert abs(got.current_a - truth.current_a) <= current_step / 2 + 1e-9
        # DEN inclinometer: one count is about one degree near level
        assert np.all(np.abs(got.inclinometer_deg - truth.inclinometer_deg) <= 0.51)


def walk(board: VirtualMBoard, steps: int, lift: float = 1.0, **overrides) -> MBoardDriver:
    driver = MBoardDriver(load_mboard_config({**FAST, **overrides}), port=board.path)
    driver.open()
    for k in range(steps):
        driver.read()
        driver.write(MotorCommand(tripod(k, lift)))
    return driver


@pytest.mark.parametrize("lift", [1.0, -1.0])
def test_the_motor_path_has_the_right_signs(standin_body, lift: float) -> None:
    with serving(standin_body) as board:
        walk(board, 54, lift).close()
        x = board.summary()["forward_m"]
    assert x * lift > 0.01  # forward with the right phase, backward with the wrong one


def test_dropped_replies_are_faults_and_the_run_goes_on(standin_body) -> None:
    with serving(standin_body, FaultPlan(drop_p=0.3, seed=3)) as board:
        driver = MBoardDriver(load_mboard_config(FAST), port=board.path)
        driver.open()
        faults = 0
        for k in range(60):
            try:
                driver.read()
            except DriverFault:
                faults += 1
            driver.write(MotorCommand(tripod(k)))
        d = driver.diagnostics()
        driver.close()
        summary = board.summary()
    assert faults == summary["dropped"] == d["failed_steps"] == d["timeouts"]
    assert 8 <= faults <= 30  # 30 % of 60, loosely
    assert d["good_steps"] == 60 - faults


def test_garbage_before_every_reply_is_resynchronised(standin_body) -> None:
    with serving(standin_body, FaultPlan(garbage_p=1.0, seed=1)) as board:
        driver = MBoardDriver(load_mboard_config(FAST), port=board.path)
        driver.open()
        got = [driver.read() for _ in range(40)]
        d = driver.diagnostics()
        driver.close()
        replies = board.replies
    assert d["failed_steps"] == 0 and d["bytes_discarded"] > 40
    for (_, truth, _), r in zip(replies, got, strict=True):
        assert np.allclose(r.light, truth.light, atol=0.5 / 249 + 1e-9)


def test_delayed_replies_beyond_the_timeout_are_faults(standin_body) -> None:
    with serving(standin_body, FaultPlan(delay_s=0.06, delay_p=0.5, seed=2)) as board:
        driver = MBoardDriver(load_mboard_config(FAST), port=board.path)
        driver.open()
        outcomes = []
        for _ in range(20):
            try:
                driver.read()
                outcomes.append(True)
            except DriverFault:
                outcomes.append(False)
        driver.close()
        delayed = board.summary()["delayed"]
    # a late reply also holds up the board's next one; the driver flushes it or treats it as garbage,
    # and recovers on the next prompt reply
    assert delayed >= 3 and outcomes.count(False) >= 3 and outcomes.count(True) >= 3


def test_a_mute_board_faults_every_step_naming_the_last_good_one(standin_body) -> None:
    with serving(standin_body, FaultPlan(mute_after=10)) as board:
        driver = MBoardDriver(load_mboard_config(FAST), port=board.path)
        driver.open()
        for _ in range(10):
            driver.read()
        for k in range(3):
            with pytest.raises(DriverFault, match=f"step {10 + k}: .*last good step 9,") as info:
                driver.read()
            assert not isinstance(info.value, MBoardLinkLost)
        driver.close()


def test_closing_the_port_after_n_frames_is_a_lost_link(standin_body) -> None:
    with serving(standin_body, FaultPlan(close_after=12)) as board:
        driver = MBoardDriver(load_mboard_config(FAST), port=board.path)
        driver.open()
        with pytest.raises(MBoardLinkLost, match="port failed") as info:
            for k in range(40):
                driver.read()
                driver.write(MotorCommand(tripod(k)))
        driver.close()
        summary = board.summary()
    assert summary["closed_by_fault"] and summary["motor_frames"] == 12
    # the board closed after the 12th frame (step 11): the step-12 read may or may not have been answered
    assert "last good step 11," in str(info.value) or "last good step 12," in str(info.value)


def test_wire_time_pacing_is_at_least_the_line_time(standin_body) -> None:
    import time

    with serving(standin_body, FaultPlan(wire_time=True)) as board:
        driver = MBoardDriver(load_mboard_config(FAST), port=board.path)
        driver.open()
        t0 = time.perf_counter()
        for _ in range(10):
            driver.read()
        per_read = (time.perf_counter() - t0) / 10
        driver.close()
    assert per_read >= (2 + 33) * 10 / 57600  # 6.08 ms: request and reply on a 57.6 kb/s 8N1 line
