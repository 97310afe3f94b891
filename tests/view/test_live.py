"""`--live`: a real WebSocket client (the ``websockets`` package) speaks the Foxglove WebSocket protocol to
`run --live` and `replay --live` on loopback (serverInfo and advertise, subscribe, binary message data)
and gets the log's channels; a stalled client, a taken port and a failing server never hurt the run."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from cli_helpers import amosctl_argv

from amosctl.errors import ConfigError
from amosctl.runtime.log import open_log
from amosctl.view import live as live_mod
from amosctl.view.live import FAILED_EVENT, SUBPROTOCOL, LiveServer, exposure_warning

websockets = pytest.importorskip("websockets")

MIN_SENSOR_MESSAGES = 20
"""At least this many /amos/sensors messages must arrive (a 4 s paced run has ~107)."""


class Received:
    """What a client saw: the advertised channels by id, and the message payloads per topic."""

    def __init__(self) -> None:
        self.channels: dict[int, dict[str, Any]] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}


async def _client(url: str, received: Received, seconds: float) -> None:
    """Connect, subscribe to every channel as it is advertised, and collect binary MessageData frames
    (opcode 1: subscription id u32, log time u64, payload) until the server goes away or time is up."""
    deadline = time.monotonic() + seconds
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo" and info["capabilities"] == []  # read-only server
        subscriptions: dict[int, str] = {}
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):
                return
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        received.channels[ch["id"]] = ch
                        sub_id = len(subscriptions) + 1
                        subscriptions[sub_id] = ch["topic"]
                        new.append({"id": sub_id, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            assert frame[0] == 1, f"unexpected binary opcode {frame[0]}"
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            received.messages.setdefault(subscriptions[sub_id], []).append((log_time, bytes(frame[13:])))


def _url_from(proc: subprocess.Popen[str], timeout: float = 60) -> str:
    """The ``ws://`` URL the command prints on stderr once the server listens."""
    found: list[str] = []
    lines: list[str] = []

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if line.startswith("live view: ") and not found:
                found.append(line.split()[2])

    threading.Thread(target=read, daemon=True).start()
    end = time.monotonic() + timeout
    while not found and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.05)
    assert found, f"no live view URL on stderr: {''.join(lines)}"
    return found[0]


def _serve_and_watch(args: list[str], cwd: Path, seconds: float) -> tuple[Received, int]:
    proc = subprocess.Popen(
        amosctl_argv(*args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        url = _url_from(proc)
        assert url.startswith("ws://127.0.0.1:")
        received = Received()
        asyncio.run(_client(url, received, seconds))
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return received, rc


@pytest.mark.slow
def test_run_live_serves_every_log_channel_to_a_websocket_client(tmp_path: Path) -> None:
    log = tmp_path / "live.mcap"
    args = ["run", "--duration", "4", "--realtime", "--live", "--live-port", "0", "--log", str(log), "--json"]
    received, rc = _serve_and_watch(args, tmp_path, seconds=30)
    assert rc == 0
    sensors = received.messages.get("/amos/sensors", [])
    assert len(sensors) >= MIN_SENSOR_MESSAGES, {t: len(m) for t, m in received.messages.items()}
    # the tee forwards whatever the writer writes: every topic of the file was advertised, same schema
    reader = open_log(log)
    recorded: dict[str, list[tuple[int, bytes]]] = {}
    for channel, message in reader.messages():
        recorded.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    schemas = _schema_names(reader)
    advertised = {ch["topic"]: ch for ch in received.channels.values()}
    assert set(recorded) <= set(advertised)
    for topic, name in schemas.items():
        assert advertised[topic]["schemaName"] == name
    # and the bytes are the file's bytes, at the file's log times
    file_sensors = dict(recorded["/amos/sensors"])
    for log_time, payload in sensors:
        assert file_sensors[log_time] == payload


def _schema_names(reader: Any) -> dict[str, str]:
    """Each topic's schema name in the log, from its Schema and Channel records."""
    names: dict[int, str] = {}
    topics: dict[str, str] = {}
    for record in reader.records():
        kind = type(record).__name__
        if kind == "Schema":
            names[record.id] = record.name
        elif kind == "Channel":
            topics[record.topic] = names.get(record.schema_id, "")
    return topics


@pytest.mark.slow
def test_replay_live_serves_the_replayed_channels(tmp_path: Path) -> None:
    from amosctl.app import RunRequest, run

    log = tmp_path / "rec.mcap"
    assert run(RunRequest(duration_s=4, log=str(log))).error is None
    args = ["replay", str(log), "--rate", "1", "--live", "--live-port", "0", "--json"]
    received, rc = _serve_and_watch(args, tmp_path, seconds=30)
    assert rc == 0
    assert len(received.messages.get("/amos/sensors", [])) >= MIN_SENSOR_MESSAGES
    topics = {ch["topic"] for ch in received.channels.values()}
    assert {"/amos/sensors", "/amos/motors", "/amos/controller", "/amos/events"} <= topics, topics
    assert not list(tmp_path.glob("*.active"))  # a replay writes no log of its own


def test_a_port_in_use_is_refused_before_the_body_moves(tmp_path: Path) -> None:
    from amosctl.app import RunRequest, run

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        log = tmp_path / "never.mcap"
        with pytest.raises(ConfigError, match="in use") as info:
            run(RunRequest(duration_s=1, log=str(log), live=True, live_port=port))
        assert info.value.exit_code == 2
    assert not log.exists() and not list(tmp_path.iterdir())


@pytest.mark.slow
def test_a_stalled_client_never_stalls_publishing() -> None:
    server = LiveServer("127.0.0.1", 0)
    try:
        server.add_schema(1, "t.Blob", "jsonschema", b'{"type":"object"}')
        server.add_channel(1, "/blob", "json", 1, {})
        payload = json.dumps({"pad": "x" * 4000}).encode()

        async def stall() -> float:
            async with websockets.connect(server.url, subprotocols=[SUBPROTOCOL], max_queue=1) as ws:
                await ws.recv()
                advertise = json.loads(await ws.recv())
                channel_id = advertise["channels"][0]["id"]
                subscribe = {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel_id}]}
                await ws.send(json.dumps(subscribe))
                await asyncio.sleep(0.3)
                start = time.perf_counter()
                for i in range(20_000):  # 80 MB to a client that reads nothing
                    server.publish(1, i, payload)
                return time.perf_counter() - start

        elapsed = asyncio.run(stall())
        assert server.error is None and server.published == 20_000
        assert elapsed < 5.0, f"publishing to a stalled client took {elapsed:.2f} s"
    finally:
        server.close()


def test_a_failing_live_server_is_an_event_and_the_run_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from amosctl.app import RunRequest, run

    class Broken:
        def __init__(self, topic: str) -> None:
            self._topic = topic

        def log(self, data: bytes, log_time: int | None = None) -> None:
            raise RuntimeError("FoxgloveError: the server went away")

        def topic(self) -> str:
            return self._topic

        def close(self) -> None:
            pass

    real = live_mod.LiveServer.add_channel

    def add_then_break(self: LiveServer, channel_id: int, topic: str, *args: Any) -> None:
        real(self, channel_id, topic, *args)
        if topic == "/amos/sensors":
            self._channels[channel_id] = Broken(topic)  # type: ignore[assignment]

    monkeypatch.setattr(live_mod.LiveServer, "add_channel", add_then_break)
    log = tmp_path / "broken.mcap"
    result = run(RunRequest(duration_s=2, log=str(log), live=True, live_port=0))
    assert result.error is None and result.summary.steps >= 50
    events = [e for e in open_log(log).events() if e.kind == FAILED_EVENT]
    assert len(events) == 1 and "went away" in events[0].data["message"]
    logged = [s.step for s in open_log(log).steps(snapshot=False)]  # the walk and the park, every step
    assert logged == list(range(len(logged))) and len(logged) >= result.summary.steps


@pytest.mark.parametrize(("host", "warned"), [
    ("127.0.0.1", False), ("127.0.0.2", False), ("::1", False), ("localhost", False),
    ("0.0.0.0", True), ("192.168.1.20", True), ("::", True), ("robot.local", True),
])  # fmt: skip
def test_only_a_loopback_host_goes_without_a_warning(host: str, warned: bool) -> None:
    warning = exposure_warning(host)
    assert (warning is not None) == warned
    if warned:
        assert warning is not None and "no authentication" in warning


def test_live_options_out_of_range_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="--live-port"):
        LiveServer("127.0.0.1", 70000)
