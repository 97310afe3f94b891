"""Live view: every channel the run log writes, served as it is written over the Foxglove SDK's WebSocket
server (``amosctl run --live``, ``amosctl replay LOG --live``); docs/logging.md#live-view.

Why a tee at the MCAP writer: the log writer (:class:`~amosctl.runtime.log.LogWriter`) encodes every
message once and hands it to its ``mcap`` writer (``register_schema`` / ``register_channel`` /
``add_message``). :class:`LiveLogWriter` is that log writer with the ``mcap`` writer wrapped in
:class:`_Tee`, which also advertises each schema and channel on the server and publishes each message's
bytes there. So the live view has exactly the log's channels, schemas and payloads, a topic added to the
writer appears live with no change here, and nothing is encoded twice. The loop sees the same
:class:`~amosctl.runtime.run_log.LogSink` it always does.

What the live path may never do is slow or break the loop:

* Publishing is ``Channel.log`` of the SDK, which queues the bytes for each subscribed client and returns;
  the network is written by the SDK's own threads. A client that reads too slowly loses the oldest
  queued messages (at most :data:`CLIENT_BACKLOG` wait per client), never stalls the step. A channel no
  client subscribed to costs one call that returns at once.
* The file is written first: the log is the record, the live view a copy.
* A failure of the live side (an exception from the SDK) stops live publishing for the rest of the run,
  is logged as a ``live_view_failed`` event, and the run goes on.

Where it listens: 127.0.0.1 unless ``--live-host`` says otherwise. The server has no authentication and
does not check the browser's Origin, so any local process or web page can read the stream; on another
address, anyone who reaches the port can. :func:`exposure_warning` says so for the command to print.
The server offers no client capabilities (no publishing, parameters or services): read-only.
"""

from __future__ import annotations

import contextlib
import ipaddress
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from amosctl.errors import ConfigError
from amosctl.runtime.log.writer import LogWriter

if TYPE_CHECKING:
    import foxglove

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port."""
CLIENT_BACKLOG = 512
"""Messages queued per client before the oldest is dropped: ~3 s of a run at 27 Hz (the SDK's default
is 1024); a client that falls further behind sees the newest data, not a growing delay."""
FAILED_EVENT = "live_view_failed"
"""The event a run logs when its live view stops."""
SUBPROTOCOL = "foxglove.sdk.v1"
"""The WebSocket subprotocol the SDK's server speaks (foxglove-sdk 0.30: it refuses a client offering
only the older ``foxglove.websocket.v1`` name with HTTP 400; the messages are the same protocol)."""


def check_live_options(host: str, port: int) -> None:
    """Refuse a port outside 0..65535 (0: any free port) or an empty host (ConfigError, exit 2)."""
    if not 0 <= port <= 65535:
        raise ConfigError(f"got {port}", field="--live-port", allowed="0..65535 (0: any free port)")
    if not host.strip():
        raise ConfigError("is empty", field="--live-host", allowed="an address or host name")


def is_loopback(host: str) -> bool:
    """True for an address only this machine reaches (127.0.0.0/8, ::1, ``localhost``)."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def exposure_warning(host: str) -> str | None:
    """What to tell the user before serving on ``host`` when it is not loopback; None when it is."""
    if is_loopback(host):
        return None
    return (
        f"--live-host {host} is not a loopback address: anyone who can reach this machine's port can read "
        "the whole run (the live view has no authentication and no origin check)"
    )


class LiveServer:
    """The SDK's WebSocket server on its own context, and the channels advertised on it.

    Channels are keyed by the log writer's MCAP channel id, so the tee can publish a message under the id
    the writer gave it. Nothing here raises once started: a failure sets :attr:`error` and stops
    publishing."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, name: str = "amosctl") -> None:
        check_live_options(host, port)
        import foxglove

        self._fg = foxglove
        self._ctx = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                context=self._ctx,
                capabilities=[],
                message_backlog_size=CLIENT_BACKLOG,
            )
        except RuntimeError as exc:  # the SDK raises RuntimeError("FoxgloveError: Failed to bind port: ...")
            why = str(exc).removeprefix("FoxgloveError: ")
            raise ConfigError(
                f"cannot serve the live view on {host}:{port}: {why}"
                + ("; choose another --live-port (0: any free port)" if "in use" in why else ""),
                field="--live-port",
            ) from None
        self.host = host
        self.port: int = self._server.port
        self._schemas: dict[int, tuple[str, str, bytes]] = {}
        self._channels: dict[int, foxglove.Channel] = {}
        self.published = 0
        """Messages handed to the server (whether or not a client took them)."""
        self.error: str | None = None
        """Why live publishing stopped (None while it runs)."""
        self._closed = False

    @property
    def url(self) -> str:
        """``ws://host:port`` for a Foxglove client's "Foxglove WebSocket" connection."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        """Remember the writer's schema ``schema_id`` for the channels that use it."""
        self._schemas[schema_id] = (name, encoding, bytes(data))

    def add_channel(
        self, channel_id: int, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> None:
        """Advertise the writer's channel ``channel_id`` (schema ``schema_id``, 0: none) to clients."""
        if self.error is not None or self._closed:
            return
        try:
            schema = None
            if schema_id in self._schemas:
                name, encoding, data = self._schemas[schema_id]
                schema = self._fg.Schema(name=name, encoding=encoding, data=data)
            self._channels[channel_id] = self._fg.Channel(
                topic,
                schema=schema,
                message_encoding=message_encoding,
                context=self._ctx,
                metadata=dict(metadata),
            )
        except Exception as exc:  # noqa: BLE001 - any SDK failure only ends the live view
            self._fail(f"advertising {topic}: {exc}")

    def publish(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        """Queue one message for the subscribed clients; returns at once (see the module docstring)."""
        if self.error is not None:
            return
        channel = self._channels.get(channel_id)
        if channel is None:
            return
        try:
            channel.log(data, log_time=log_time_ns)
        except Exception as exc:  # noqa: BLE001 - any SDK failure only ends the live view
            self._fail(f"publishing on {channel.topic()}: {exc}")
            return
        self.published += 1

    def _fail(self, why: str) -> None:
        self.error = why
        self.close()

    def close(self) -> None:
        """Stop the server (clients are disconnected). Idempotent, never raises."""
        if self._closed:
            return
        self._closed = True
        for channel in self._channels.values():
            with contextlib.suppress(Exception):  # closing what may already be broken
                channel.close()
        with contextlib.suppress(Exception):
            self._server.stop()


class _Tee:
    """The ``mcap`` writer's interface: every call goes to the real writer; schemas, channels and messages
    are also given to the live server (messages after the file, and only with ``record`` unset, not to
    the file at all)."""

    def __init__(self, inner: Any, live: LiveServer, *, record: bool = True) -> None:
        self._inner = inner
        self._live = live
        self._record = record

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = int(self._inner.register_schema(name, encoding, data))
        self._live.add_schema(sid, name, encoding, data)
        return sid

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        cid = int(self._inner.register_channel(topic, message_encoding, schema_id, metadata or {}))
        self._live.add_channel(cid, topic, message_encoding, schema_id, metadata or {})
        return cid

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        if self._record:
            self._inner.add_message(channel_id, log_time, data, publish_time, sequence)
        self._live.publish(channel_id, log_time, data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class LiveLogWriter(LogWriter):
    """A :class:`LogWriter` whose every channel is also served live (see the module docstring).

    It owns the server: :meth:`close` stops it. A live failure is logged once as a
    :data:`FAILED_EVENT` event at the next write, with the reason."""

    _record_messages = True

    def __init__(self, *args: Any, live: LiveServer, **kwargs: Any) -> None:
        self.live = live
        self._live_reported = False
        try:
            super().__init__(*args, **kwargs)
        except BaseException:
            live.close()
            raise

    # LogWriter keeps its mcap writer in ``self._w``; the setter wraps whatever it assigns, so every
    # channel it registers, now or in a later version, goes through the tee.
    @property
    def _w(self) -> Any:
        return self.__dict__["_tee"]

    @_w.setter
    def _w(self, writer: Any) -> None:
        self.__dict__["_tee"] = _Tee(writer, self.live, record=self._record_messages)

    def write_step(self, step: int, t: float, *args: Any, **kwargs: Any) -> None:
        super().write_step(step, t, *args, **kwargs)
        self._report_live(t)

    def write_event(self, t: float, kind: str, data: Any = None) -> None:
        super().write_event(t, kind, data)
        self._report_live(t)

    def _report_live(self, t: float) -> None:
        if self.live.error is None or self._live_reported:
            return
        self._live_reported = True
        super().write_event(t, FAILED_EVENT, {"message": self.live.error, "published": self.live.published})

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.live.close()


class LiveOnlyWriter(LiveLogWriter):
    """The live view of a run that keeps no log (``replay --live``): the same writer, so the same
    channels, but messages go only to the server. Its MCAP file holds just the header, metadata and
    channel records and lives in a private temporary folder removed by :meth:`close`."""

    _record_messages = False

    def __init__(self, metadata: Any, snapshot_names: Any, config: Any = None, *, live: LiveServer) -> None:
        self._tmp = Path(tempfile.mkdtemp(prefix="amosctl-live-"))
        try:
            super().__init__(self._tmp / "live.mcap", metadata, snapshot_names, config, live=live)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise

    def flush(self) -> None:
        """Nothing to flush but channel records; skipped so a replay never waits on the disk."""

    def close(self) -> None:
        try:
            super().close()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)


def start_live(host: str, port: int, announce: Callable[[str], None] | None = None) -> LiveServer:
    """Start the server (ConfigError when the address cannot be bound: before the body moves) and tell
    ``announce`` its URL."""
    server = LiveServer(host, port)
    if announce is not None:
        announce(server.url)
    return server
