"""Arbitrary byte streams into the stream decoders and the reply decoder.

Convention checked here (documented in amosctl.drivers.mboard.protocol): nothing raises but the driver's
own error type (DriverError; FrameError is one), and every decoded value is finite except NaN where the
wiring has no sensor (an inclinometer not installed) or the byte was flagged out of range.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.drivers.base import DriverError
from amosctl.drivers.mboard import MBoardCodec, ReplyDecoder, load_mboard_config
from amosctl.drivers.mboard.protocol import MOTOR_FRAME_LEN, REPLY_LEN, CommandParser, MotorFrame
from amosctl.robot import LEG_NAMES, LIGHT_NAMES, US_NAMES

CODECS = {
    "v2": MBoardCodec(load_mboard_config()),
    "v2+incl": MBoardCodec(load_mboard_config({"sensors": {"inclinometer": {"installed": True}}})),
    "v1": MBoardCodec(load_mboard_config(wiring="v1")),
}
chunks = st.lists(st.binary(max_size=80), max_size=12)


def check_reading(codec_name: str, decoded) -> None:
    r = decoded.reading
    flagged = set(decoded.out_of_range)
    named = {
        **{f"foot_contact.{n}": v for n, v in zip(LEG_NAMES, r.foot_contact, strict=True)},
        **{f"ir.{n}": v for n, v in zip(LEG_NAMES, r.ir, strict=True)},
        **{f"ultrasonic.{n}": v for n, v in zip(US_NAMES, r.ultrasonic, strict=True)},
        **{f"light.{n}": v for n, v in zip(LIGHT_NAMES, r.light, strict=True)},
        "current": r.current_a,
    }
    for name, value in named.items():
        if math.isnan(value):
            assert name in flagged, f"{name} NaN but not flagged"
        else:
            assert math.isfinite(value)
            if name != "current":
                assert 0.0 <= value <= 1.0, name
    for name, value in zip(("roll", "pitch"), r.inclinometer_deg, strict=True):
        if codec_name != "v2+incl":
            assert math.isnan(value)  # not installed
        elif math.isnan(value):
            assert f"inclinometer.{name}" in flagged
        else:
            assert -90.0 <= value <= 90.0


@settings(max_examples=400, deadline=None)
@given(parts=chunks, codec_name=st.sampled_from(sorted(CODECS)))
def test_reply_decoder_on_arbitrary_streams(parts: list[bytes], codec_name: str) -> None:
    codec = CODECS[codec_name]
    decoder = ReplyDecoder()
    for part in parts:
        try:
            decoder.feed(part)
            frame = decoder.candidate()
            if frame is not None:
                assert len(frame) == REPLY_LEN and frame[-1] == 0
                check_reading(codec_name, codec.decode_reply(decoder.accept()))
            else:
                decoder.accept()  # no candidate: must raise the driver's error
                raise AssertionError("accept() without a candidate returned")
        except DriverError:
            pass
    assert decoder.bytes_seen == sum(len(p) for p in parts)


@settings(max_examples=400, deadline=None)
@given(frame=st.binary(max_size=40), codec_name=st.sampled_from(sorted(CODECS)))
def test_decode_reply_on_arbitrary_bytes(frame: bytes, codec_name: str) -> None:
    codec = CODECS[codec_name]
    try:
        decoded = codec.decode_reply(frame)
    except DriverError:
        assert len(frame) != REPLY_LEN or frame[-1] != 0
        return
    check_reading(codec_name, decoded)
    assert np.array_equal(decoded.raw, np.frombuffer(frame[:32], dtype=np.uint8))


@settings(max_examples=300, deadline=None)
@given(parts=chunks)
def test_board_side_parser_on_arbitrary_streams(parts: list[bytes]) -> None:
    codec = CODECS["v2"]
    parser = CommandParser()
    for part in parts:
        for command in parser.feed(part):
            if isinstance(command, MotorFrame):
                assert len(command.frame) == MOTOR_FRAME_LEN
                m = codec.decode_motors(command.frame)
                assert np.isfinite(m).all() and (np.abs(m) <= 1.0).all()


@settings(max_examples=200, deadline=None)
@given(
    garbage=st.binary(max_size=60),
    values=st.lists(st.integers(1, 255), min_size=32, max_size=32),
)
def test_a_reply_after_garbage_is_found_when_it_is_last(garbage: bytes, values: list[int]) -> None:
    """With no 0 inside the data, the last 33 bytes ending in sync are exactly the reply."""
    reply = bytes(values) + b"\x00"
    decoder = ReplyDecoder()
    decoder.feed(garbage)
    decoder.feed(reply)
    assert decoder.accept() == reply


@settings(max_examples=60, deadline=None)
@given(answer=st.lists(st.binary(min_size=1, max_size=50), min_size=0, max_size=4))
def test_the_driver_over_a_pty_survives_arbitrary_answers(answer: list[bytes]) -> None:
    """The real driver, a real pty, arbitrary bytes as the board's answer: a reading within the
    convention, or the driver's own error; never anything else, never a hang."""
    import os
    import threading
    import time
    import tty

    from amosctl.drivers.mboard import MBoardDriver

    master, slave = os.openpty()
    tty.setraw(slave)
    config = load_mboard_config({"reply_timeout_s": 0.01})
    driver = MBoardDriver(config, port=os.ttyname(slave))
    try:
        driver.open()

        def board() -> None:
            os.read(master, 2)
            for part in answer:
                os.write(master, part)
                time.sleep(0.0005)

        thread = threading.Thread(target=board, daemon=True)
        thread.start()
        t0 = time.monotonic()
        try:
            driver.read()
            assert driver.last_reply is not None
            check_reading("v2", driver.last_reply)
        except DriverError:
            pass
        assert time.monotonic() - t0 < 0.5
        thread.join(timeout=1)
    finally:
        driver.close()
        os.close(master)
        os.close(slave)
