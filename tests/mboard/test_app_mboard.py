"""The MBoard use cases called as a library (``amosctl.app.mboard``), without the command line."""

from __future__ import annotations

import json
import threading

import pytest

from amosctl.app.mboard import BoardCheckRequest, VirtualBoardRequest, check_board, serve_virtual_board
from amosctl.drivers.mboard import FaultPlan
from amosctl.errors import ConfigError


def test_check_board_decodes_every_channel_of_one_reply(board) -> None:
    data = bytearray([100] * 32 + [0])
    data[13 - 1] = 60  # v2 foot contact R1
    board.answer(bytes(data))
    result = check_board(BoardCheckRequest(port=board.path))
    by_channel = {c.channel: c for c in result.channels}
    assert len(result.channels) == 32 and result.revision == "v2"
    assert by_channel[13].name == "foot_contact.R1" and by_channel[13].raw == 60
    assert by_channel[13].unit == "0..1" and by_channel[29].unit == "A"
    assert by_channel[3].name is None and by_channel[3].value is None and by_channel[3].unit is None
    as_json = json.loads(json.dumps(result.as_dict()))
    assert list(as_json) == ["port", "wiring", "revision", "round_trip_ms", "channels"]
    assert list(as_json["channels"][0]) == ["channel", "name", "raw", "value", "unit", "flag"]


def test_a_bad_timeout_names_the_config_key(board) -> None:
    with pytest.raises(ConfigError) as info:
        check_board(BoardCheckRequest(port=board.path, timeout_s=5.0))
    assert info.value.field == "mboard.reply_timeout_s" and info.value.allowed == "> 0.0, <= 1.0"


def test_a_record_file_that_cannot_be_written_is_refused_before_the_simulator_starts(tmp_path) -> None:
    request = VirtualBoardRequest(record=tmp_path / "missing" / "r.jsonl")
    with pytest.raises(ConfigError, match="cannot write the record file"):
        serve_virtual_board(request, should_stop=lambda: True)


def test_serve_until_stopped_returns_the_summary(tmp_path) -> None:
    stop = threading.Event()
    ready: list[str] = []
    request = VirtualBoardRequest(faults=FaultPlan(seed=2), record=tmp_path / "r.jsonl")

    def on_ready(path: str, config: object) -> None:
        ready.append(path)
        stop.set()  # nothing will talk to it: stop at once

    summary = serve_virtual_board(request, should_stop=stop.is_set, on_ready=on_ready)
    data = summary.as_dict()
    assert ready == [data["port"]] and data["world"] == "flat" and data["requests"] == 0
    assert summary.error is None and summary.forward_m == 0.0 and not summary.fell
