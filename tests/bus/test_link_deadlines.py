"""Each link's reply deadline over a real pty, per protocol: a status packet that came while the link's
thread was not running (a stopped process, a starved thread) is read; one that never came in time is a
timeout naming the servo, within a bounded wait."""

from __future__ import annotations

import os
import threading
import time
import tty
from collections.abc import Callable, Iterator
from types import SimpleNamespace

import pytest

import amosctl.drivers.bus.links as links
from amosctl.drivers.bus.links import BusError, BusLink, open_link
from amosctl.drivers.bus.packets import encode

PROTOCOLS = ("dynamixel1", "dynamixel2", "feetech")
SERVO = 7
ADDRESS = 36  # any: the hand-played servo answers whatever is asked


def _answer_after(master: int, protocol: str, delay_s: float, params: bytes) -> threading.Thread:
    """Read the one request, then send the servo's status packet ``delay_s`` later."""

    def run() -> None:
        os.read(master, 64)
        time.sleep(delay_s)
        os.write(master, encode(protocol, SERVO, 0, params, status=True))  # type: ignore[arg-type]

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


@pytest.fixture(params=PROTOCOLS)
def pty_link(request: pytest.FixtureRequest) -> Iterator[tuple[int, str, BusLink]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    link = open_link(request.param, os.ttyname(slave), 1_000_000, timeout_ms=5.0)
    yield master, request.param, link
    link.close()
    for fd in (master, slave):
        os.close(fd)


def _away_once(clock: Callable[[], float], when: int) -> Callable[[], float]:
    """``clock``, except that its ``when``-th reading first waits 150 ms: the thread was not running."""
    calls = {"n": 0}

    def reading() -> float:
        calls["n"] += 1
        if calls["n"] == when:
            time.sleep(0.15)
        return clock()

    return reading


def test_a_status_that_came_while_the_link_was_not_running_is_read(pty_link, monkeypatch) -> None:
    master, protocol, link = pty_link
    if protocol == "feetech":  # our codec: its clock is the links module's
        clock = SimpleNamespace(monotonic=_away_once(time.monotonic, 2), sleep=time.sleep)
        monkeypatch.setattr(links, "time", clock)
    else:  # the SDK asks its port handler how long the transaction has waited
        port = link._port  # type: ignore[attr-defined]
        monkeypatch.setattr(port, "getTimeSinceStart", _away_once(port.getTimeSinceStart, 1))
    thread = _answer_after(master, protocol, 0.05, b"\x34\x12")  # 50 ms: long past the deadline
    assert link.read(SERVO, ADDRESS, 2) == b"\x34\x12"
    thread.join(timeout=2)


def test_a_status_that_never_came_in_time_is_a_timeout_naming_the_servo(pty_link) -> None:
    master, protocol, link = pty_link
    thread = _answer_after(master, protocol, 0.3, b"\x00\x00")  # far too late, the thread there all along
    t0 = time.monotonic()
    with pytest.raises(BusError) as info:
        link.read(SERVO, ADDRESS, 2)
    assert info.value.kind == "timeout" and info.value.servo_id == SERVO
    assert time.monotonic() - t0 < 0.2
    thread.join(timeout=2)
