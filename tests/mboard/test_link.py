"""The link over a real pty: resynchronisation after garbage and short reads, timeouts as faults naming
port, step and last good step, the port vanishing mid-run, parking on close, and the
commands' messages (no traceback)."""

from __future__ import annotations

import subprocess
import time
from types import SimpleNamespace

import numpy as np
import pytest
from cli_helpers import run_amosctl

from amosctl.drivers.base import DriverError, DriverFault
from amosctl.drivers.mboard import MBoardDriver, MBoardLinkLost, load_mboard_config
from amosctl.robot import MotorCommand

FAST = {"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0, "reply_timeout_s": 0.03}


def reply(fill: int) -> bytes:
    """A reply whose foot-contact R1 byte (channel 13, (x - 15)/75) is ``fill``; the rest 100."""
    data = bytearray([100] * 32)
    data[13 - 1] = fill
    return bytes(data) + b"\x00"


def r1(fill: int) -> float:
    return min(1.0, max(0.0, (fill - 15) / 75))


def test_resync_after_garbage_before_the_reply(board) -> None:
    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        # garbage with sync bytes and a reply-sized run in it (e.g. a late reply), then the real reply
        # after a gap shorter than resync_quiet_s (2 ms): the last 33 bytes ending in sync win
        garbage = bytes([0x00, 0x55] * 20) + bytes(40) + bytes([7, 9, 0])
        board.answer(garbage, reply(60), gap_s=0.0005)
        r = driver.read()
        board.join()
        assert r.foot_contact[0] == pytest.approx(r1(60))
        d = driver.diagnostics()
        assert d["resyncs"] == 1 and d["bytes_discarded"] >= len(garbage)
        # the next step is clean again
        board.answer(reply(75))
        assert driver.read().foot_contact[0] == pytest.approx(r1(75))
        board.join()
        assert driver.diagnostics()["resyncs"] == 1


def test_garbage_in_the_same_write_as_the_reply(board) -> None:
    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        board.answer(bytes([3, 0, 0, 200, 0]) * 11 + reply(45))
        assert driver.read().foot_contact[0] == pytest.approx(r1(45))
        board.join()


def test_short_reply_is_a_fault_and_the_next_step_recovers(board) -> None:
    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        board.answer(reply(50)[:20])  # the board's reply is cut short
        with pytest.raises(DriverFault, match="no complete sensor reply"):
            driver.read()
        board.join()
        board.answer(reply(80))  # the stale fragment is flushed; the new reply decodes
        assert driver.read().foot_contact[0] == pytest.approx(r1(80))
        board.join()
        assert driver.diagnostics()["consecutive_failures"] == 0


def test_a_reply_that_arrived_while_the_driver_was_not_running_is_not_a_timeout(board, monkeypatch) -> None:
    """The reply's second half comes after the deadline, but before the driver's thread runs again (a
    stopped or starved process): at its late look the whole reply is there, so the step reads it."""
    import amosctl.drivers.mboard.driver as driver_module

    real = time.monotonic
    calls = {"n": 0}

    def descheduled_once() -> float:
        calls["n"] += 1
        if calls["n"] == 2:  # the deadline check after the first, short read: the thread was away
            time.sleep(0.15)
        return real()

    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        whole = reply(66)
        board.answer(whole[:20], whole[20:], gap_s=0.06)  # the rest 60 ms later, past the 30 ms deadline
        clock = SimpleNamespace(monotonic=descheduled_once, sleep=time.sleep)  # the driver's clock only
        monkeypatch.setattr(driver_module, "time", clock)
        r = driver.read()
        monkeypatch.undo()
        board.join()
        assert calls["n"] >= 2 and r.foot_contact[0] == pytest.approx(r1(66))
        assert driver.diagnostics()["timeouts"] == 0


def test_every_timeout_is_a_fault_naming_port_step_and_last_good_step(board) -> None:
    """A silent board: each step is a DriverFault (never the final DriverError: how many in a row end the
    run is the loop's ``loop.fault_limit``, see tests/runtime/test_loop.py and test_end_to_end.py)."""
    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        for fill in (40, 50):
            board.answer(reply(fill))
            driver.read()
            board.join()
        t0 = time.monotonic()
        for k in range(4):
            with pytest.raises(DriverFault) as info:
                driver.read()
            assert not isinstance(info.value, MBoardLinkLost)
            message = str(info.value)
            assert board.path in message
            assert f"step {2 + k}:" in message
            assert "no complete sensor reply" in message
            assert "last good step 1," in message
            assert f"{2 * 33} bytes received" in message
            assert driver.diagnostics()["consecutive_failures"] == k + 1
        elapsed = time.monotonic() - t0
        assert elapsed < 4 * 0.03 + 0.5  # each timeout is bounded: no hang
        # the port still works, so the loop can still park the legs
        assert board.read(8) == b"\x02\x00" * 4  # the four unanswered requests
        driver.write(MotorCommand(np.zeros(19)))
        assert board.read(34)[0] == 0x01


def test_port_vanishing_mid_run_is_the_drivers_error(board) -> None:
    config = load_mboard_config(FAST)
    driver = MBoardDriver(config, port=board.path)
    driver.open()
    board.answer(reply(60))
    driver.read()
    board.join()
    driver.write(MotorCommand(np.zeros(19)))
    board.read(34)
    board.unplug()
    with pytest.raises(MBoardLinkLost) as info:
        driver.read()
        driver.write(MotorCommand(np.zeros(19)))
    message = str(info.value)
    assert board.path in message and "last good step 0" in message and "port failed" in message
    with pytest.raises(DriverError):
        driver.write(MotorCommand(np.zeros(19)))
    driver.close()
    driver.close()  # idempotent


def test_close_parks_with_the_last_frame_and_a_configured_pose(board) -> None:
    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        driver.write(MotorCommand(np.full(19, 0.25)))
        sent = board.read(34)
    assert board.read(34) == sent  # close() repeated the last frame (the loop's park pose)
    pose = [0.0] * 6 + [0.4] * 6 + [-0.6] * 6 + [0.0]
    config = load_mboard_config({**FAST, "park_pose": pose})
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        driver.write(MotorCommand(np.full(19, 0.25)))
        board.read(34)
    parked = board.read(34)
    # v2 CR0 (channel 23, 6 -> 250) at 0.4 - 0.1: int(0.65 * 244 + 6) = 164; TR0 (22, 243 -> 6) at 0: 124
    assert parked[23] == int(((0.4 - 0.1 + 1) / 2) * (250 - 6) + 6) == 164
    assert parked[22] == 124


def test_close_without_any_command_sends_nothing(board) -> None:
    import select

    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
    ready, _, _ = select.select([board.master], [], [], 0.1)
    assert not ready


def test_start_names_the_problem_when_nothing_answers(board) -> None:
    with MBoardDriver(load_mboard_config(FAST), port=board.path) as driver:
        driver.open()
        with pytest.raises(DriverError, match="did not answer the first sensor request") as info:
            driver.start()
        assert not isinstance(info.value, DriverFault)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return run_amosctl(*args, timeout=60)


@pytest.mark.slow
def test_mboard_check_errors_are_messages_not_tracebacks(board) -> None:
    silent = run_cli("mboard-check", "--port", board.path, "--timeout", "0.05")
    assert silent.returncode == 1
    assert "did not answer" in silent.stderr and "Traceback" not in silent.stderr + silent.stdout
    missing = run_cli("mboard-check", "--port", "/dev/does-not-exist-amosctl")
    assert missing.returncode == 1
    assert "cannot open the MBoard port" in missing.stderr and "Traceback" not in missing.stderr
    bad = run_cli("mboard-check", "--port", board.path, "--wiring", "v9")
    assert bad.returncode == 2 and "amos2-v1, amos2-v2" in bad.stderr
    typo = run_cli("mboard-check", "--port", board.path, "--timeout", "abc")
    assert typo.returncode == 2 and "--timeout" in typo.stderr and "Traceback" not in typo.stderr


def test_mboard_check_prints_raw_and_scaled_channels(board) -> None:
    import json

    board.answer(reply(60))
    done = run_cli("mboard-check", "--port", board.path, "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    by_channel = {c["channel"]: c for c in result["channels"]}
    assert by_channel[13]["name"] == "foot_contact.R1" and by_channel[13]["raw"] == 60
    assert by_channel[13]["value"] == pytest.approx(r1(60))
    assert by_channel[3]["name"] is None and by_channel[3]["raw"] == 100
    assert by_channel[29]["value"] == pytest.approx((100 * 5 / 256 - 2.5) / 0.037)


def test_find_port_lists_ports_as_json() -> None:
    import json

    from serial.tools import list_ports

    done = run_cli("find-port", "--json")
    assert done.returncode == 0, done.stderr
    ports = json.loads(done.stdout)
    assert [p["device"] for p in ports] == sorted(p.device for p in list_ports.comports())
    for p in ports:
        assert {"device", "description", "vid", "pid", "serial_number", "latency_timer_ms"} <= set(p)


def test_mboard_sim_rejects_bad_fault_options_by_their_name() -> None:
    done = run_cli("mboard-sim", "--drop", "2")
    assert done.returncode == 2
    assert "--drop" in done.stderr and "<= 1.0" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.slow
def test_mboard_check_takes_wiring_and_port_from_a_profile(board, tmp_path) -> None:
    import json

    profile = tmp_path / "robot.toml"
    profile.write_text(
        f'extends = "flat"\n[mboard]\nwiring = "v1"\nport = "{board.path}"\n'
        "[mboard.sensors.current]\nchannel = 31\n",
        encoding="utf-8",
    )
    data = bytearray([100] * 32 + [0])
    data[10 - 1] = 107  # v1 R0_fs (paper R1) is channel 10: (107 - 7)/200 = 0.5
    board.answer(bytes(data))
    done = run_cli("mboard-check", "--profile", str(profile), "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["revision"] == "v1" and result["port"] == board.path
    by_channel = {c["channel"]: c for c in result["channels"]}
    assert by_channel[10]["name"] == "foot_contact.R1" and by_channel[10]["value"] == pytest.approx(0.5)
    assert by_channel[31]["name"] == "current" and by_channel[27]["name"] is None  # the profile's override
    both = run_cli("mboard-check", "--profile", str(profile), "--wiring", "v2")
    assert both.returncode == 2 and "not both" in both.stderr


def test_a_babbling_line_is_a_fault_not_a_hang(board) -> None:
    import threading

    stop = threading.Event()

    def babble() -> None:
        # zeros: every byte looks like a sync. Written back to back whenever the pty has room, so the line
        # is never quiet for the driver's resync wait: a 1 ms sleep here let a loaded machine leave 2 ms
        # gaps, and such a gap makes 33 zeros a (rightly) complete frame, not the babble under test.
        import select

        while not stop.is_set():
            if select.select([], [board.master], [], 0.05)[1]:  # never block past the stop
                board.send(bytes(40))

    thread = threading.Thread(target=babble, daemon=True)
    thread.start()
    try:
        quiet = {**FAST, "resync_quiet_s": 0.01}  # a gap this long needs a stalled writer thread
        with MBoardDriver(load_mboard_config(quiet), port=board.path) as driver:
            driver.open()
            t0 = time.monotonic()
            with pytest.raises(DriverFault, match="no complete sensor reply"):
                driver.read()
            assert time.monotonic() - t0 < 0.03 + 0.1
    finally:
        stop.set()
        thread.join(timeout=2)
