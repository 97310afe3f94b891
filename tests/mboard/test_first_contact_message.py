"""First contact over a real pty that never answers: the message says what happened once, with the baud
rate, and not the internal step number of the contact read."""

from __future__ import annotations

import pytest

from amosctl.drivers.base import DriverError
from amosctl.drivers.mboard import MBoardDriver, load_mboard_config

FAST = {"wait_before_motor_s": 0.0, "wait_after_motor_s": 0.0, "reply_timeout_s": 0.03}


def test_silent_board_message_gives_the_advice_once(board) -> None:
    config = load_mboard_config(FAST)
    with MBoardDriver(config, port=board.path) as driver:
        driver.open()
        with pytest.raises(DriverError) as info:
            driver.start()
    message = str(info.value)
    assert message.count("Check the cable") == 1, message
    assert f"({config.baud})" in message
    assert "step -1" not in message
    assert board.path in message and "within 30 ms" in message
