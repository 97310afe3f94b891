"""The wire under the bus driver: ping, read, write, sync write and the per-step block read of each servo.

Two implementations of one small interface (:class:`BusLink`):

* :class:`SdkLink` - Dynamixel Protocol 1.0 and 2.0 through ROBOTIS's ``dynamixel-sdk`` (PortHandler,
  PacketHandler, GroupSyncWrite, GroupSyncRead). Protocol 2.0 reads all servos with one SYNC READ;
  Protocol 1.0 has none, so the step reads each servo in turn (one READ and one status per servo: that is
  part of its wire floor, docs/buses.md#wire-floor). The SDK's packet timeout is replaced by the body's
  ``timeout_ms`` plus the wire time of the expected reply.
* :class:`FeetechLink` - Feetech STS/SCS with our own codec (:mod:`.packets`) over pyserial: ROBOTIS's SDK
  does not speak Feetech's SYNC READ, and no maintained Feetech SDK on PyPI is one we want to depend on;
  the protocol is small (docs/buses.md#protocols).

Failures raise :class:`BusError` with the servo ID and what went wrong (``timeout``, ``checksum``); the
driver turns them into DriverFaults naming port, ID and step. Servo error bits in a status packet
(overload, overheating, voltage) are not failures: they are collected in :attr:`BusLink.servo_errors`.
"""

from __future__ import annotations

import abc
import contextlib
import time
from typing import Any, Literal

import serial

from amosctl.drivers.bus.packets import (
    BROADCAST_ID,
    PING,
    READ,
    SYNC_READ,
    SYNC_WRITE,
    WRITE,
    PacketReader,
    Protocol,
    addr_len,
    encode,
    packet_len,
    sync_write_params,
    write_params,
)
from amosctl.drivers.pty_device import BITS_PER_BYTE

POLL_S = 0.0002
"""How long a waiting transaction blocks on the port before it looks again (s)."""

Failure = Literal["timeout", "checksum", "port"]


class BusError(Exception):
    """One transaction failed: ``kind`` is timeout, checksum or port; ``servo_id`` the servo asked."""

    def __init__(self, kind: Failure, servo_id: int | None, detail: str) -> None:
        super().__init__(detail)
        self.kind = kind
        self.servo_id = servo_id
        self.detail = detail


class BusLink(abc.ABC):
    """The bus operations the driver, bus-scan and calibrate-joints need."""

    protocol: Protocol

    def __init__(self) -> None:
        self.servo_errors: dict[int, int] = {}
        """The last nonzero error byte each servo reported (servo ID -> error bits)."""
        self.transactions = 0

    @abc.abstractmethod
    def ping(self, servo_id: int) -> int:
        """The servo's model number (the ping, then a read of the model number where the ping has none)."""

    @abc.abstractmethod
    def read(self, servo_id: int, address: int, length: int) -> bytes:
        """``length`` bytes of the servo's control table from ``address``."""

    @abc.abstractmethod
    def write(self, servo_id: int, address: int, data: bytes) -> None:
        """Write ``data`` at ``address`` and wait for the servo's status."""

    @abc.abstractmethod
    def sync_write(self, address: int, length: int, data: dict[int, bytes]) -> None:
        """One broadcast SYNC WRITE of ``length`` bytes per servo; no reply."""

    @abc.abstractmethod
    def read_block(self, ids: list[int], address: int, length: int) -> dict[int, bytes]:
        """Each servo's ``length`` bytes at ``address``: one SYNC READ, or one READ per servo."""

    @abc.abstractmethod
    def close(self) -> None: ...

    def _status_error(self, servo_id: int, error: int) -> None:
        if error:
            self.servo_errors[servo_id] = error
        else:
            self.servo_errors.pop(servo_id, None)


# ------------------------------------------------------------------------------------------ ROBOTIS SDK


def _port_handler(port: str, timeout_ms: float) -> Any:
    """A dynamixel-sdk PortHandler whose packet timeout is the replies' wire time plus ``timeout_ms`` per
    expected status packet (the SDK's own is twice a 16 ms USB latency timer plus 2 ms, whatever the bus)."""
    from dynamixel_sdk import PortHandler

    class _Port(PortHandler):  # type: ignore[misc]
        statuses = 1
        """Status packets the next transaction waits for (a sync read: one per servo)."""

        late_look = False
        """Whether this transaction's deadline was already excused once for bytes waiting."""

        def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - the SDK's name
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + timeout_ms * self.statuses
            self.late_look = False

        def isPacketTimeout(self) -> bool:  # noqa: N802 - the SDK's name
            if self.getTimeSinceStart() <= self.packet_timeout:
                return False
            # bytes that came while this thread was not running (a stopped process, a starved thread)
            # are read once more before the servo is called silent
            if not self.late_look and self.ser.in_waiting:
                self.late_look = True
                return False
            self.packet_timeout = 0  # as the SDK's own: the transaction is over
            return True

        def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - the SDK's name
            ok = bool(super().setupPort(cflag_baud))
            # the SDK polls a non-blocking port in a busy loop while it waits for a status packet; a read
            # that waits up to POLL_S for its bytes leaves the CPU to others (a virtual bus, the loop)
            self.ser.timeout = POLL_S
            return ok

    return _Port(port)


class SdkLink(BusLink):
    """Dynamixel Protocol 1.0 / 2.0 through ``dynamixel-sdk``."""

    def __init__(self, protocol: Protocol, port: str, baud: int, timeout_ms: float) -> None:
        super().__init__()
        from dynamixel_sdk import PacketHandler

        self.protocol = protocol
        self.port_name = port
        self._port = _port_handler(port, timeout_ms)
        self._ph = PacketHandler(1.0 if protocol == "dynamixel1" else 2.0)
        self._sync_write: Any = None
        self._sync_read: Any = None
        try:
            opened = self._port.openPort() and self._port.setBaudRate(baud)
        except (serial.SerialException, OSError) as exc:
            raise BusError("port", None, f"cannot open {port}: {exc}") from None
        if not opened:
            raise BusError("port", None, f"cannot open {port} at {baud} bit/s")

    def _check(self, result: int, error: int, servo_id: int, what: str) -> None:
        from dynamixel_sdk import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS

        self.transactions += 1
        if result == COMM_SUCCESS:
            self._status_error(servo_id, error)
            return
        if result == COMM_RX_TIMEOUT:
            raise BusError("timeout", servo_id, f"no status packet for {what}")
        if result == COMM_RX_CORRUPT:
            raise BusError(
                "checksum", servo_id, f"corrupt status packet (bad checksum or cut short) for {what}"
            )
        raise BusError("port", servo_id, f"{what}: {self._ph.getTxRxResult(result)}")

    def ping(self, servo_id: int) -> int:
        number, result, error = self._ph.ping(self._port, servo_id)
        self._check(result, error, servo_id, "ping")
        return int(number)

    def read(self, servo_id: int, address: int, length: int) -> bytes:
        data, result, error = self._ph.readTxRx(self._port, servo_id, address, length)
        self._check(result, error, servo_id, f"read of {length} bytes at {address}")
        return bytes(data)

    def write(self, servo_id: int, address: int, data: bytes) -> None:
        result, error = self._ph.writeTxRx(self._port, servo_id, address, len(data), list(data))
        self._check(result, error, servo_id, f"write at {address}")

    def sync_write(self, address: int, length: int, data: dict[int, bytes]) -> None:
        from dynamixel_sdk import COMM_SUCCESS, GroupSyncWrite

        group = self._sync_write
        if group is None or group.start_address != address or group.data_length != length:
            group = self._sync_write = GroupSyncWrite(self._port, self._ph, address, length)
        group.clearParam()
        for servo_id, value in data.items():
            group.addParam(servo_id, list(value))
        result = group.txPacket()
        self.transactions += 1
        if result != COMM_SUCCESS:
            raise BusError("port", None, f"sync write failed: {self._ph.getTxRxResult(result)}")

    def read_block(self, ids: list[int], address: int, length: int) -> dict[int, bytes]:
        if self.protocol == "dynamixel1":  # no SYNC READ in Protocol 1.0: one READ per servo
            return {servo_id: self.read(servo_id, address, length) for servo_id in ids}
        from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead

        group = self._sync_read
        if group is None or group.start_address != address or group.data_length != length:
            group = self._sync_read = GroupSyncRead(self._port, self._ph, address, length)
            for servo_id in ids:
                group.addParam(servo_id)
        self._port.statuses = len(ids)
        try:
            result = group.txRxPacket()
        finally:
            self._port.statuses = 1
        if result != COMM_SUCCESS:
            failed = next((i for i in ids if not group.data_dict.get(i)), ids[0])
            self._check(result, 0, failed, f"sync read of {length} bytes at {address}")
        self.transactions += 1
        return {servo_id: bytes(group.data_dict[servo_id]) for servo_id in ids}

    def close(self) -> None:
        if self._port.is_open:
            self._port.closePort()


# ------------------------------------------------------------------------------------------ Feetech


class FeetechLink(BusLink):
    """Feetech STS/SCS over pyserial with :mod:`.packets`."""

    protocol: Protocol = "feetech"

    def __init__(self, port: str, baud: int, timeout_ms: float) -> None:
        super().__init__()
        self.port_name = port
        self.timeout_s = timeout_ms / 1000.0
        self._byte_s = BITS_PER_BYTE / baud
        self._reader = PacketReader("feetech")
        try:
            self._ser = serial.serial_for_url(port, baudrate=baud, timeout=0, write_timeout=0.1)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise BusError("port", None, f"cannot open {port}: {exc}") from None

    def _send(self, packet: bytes) -> None:
        try:
            self._ser.reset_input_buffer()
            self._ser.write(packet)
        except (serial.SerialException, OSError) as exc:
            raise BusError("port", None, f"the port failed ({exc})") from None
        self.transactions += 1

    def _statuses(self, ids: list[int], length: int, what: str) -> dict[int, bytes]:
        """Wait for one status packet from each of ``ids`` in turn, each with ``length`` data bytes."""
        self._reader.reset()
        wire = packet_len("feetech", length) * self._byte_s * len(ids)
        deadline = time.monotonic() + self.timeout_s * len(ids) + wire
        out: dict[int, bytes] = {}
        pending = list(ids)
        late_look = False
        while pending:
            try:
                data = self._ser.read(self._ser.in_waiting or 1)
            except (serial.SerialException, OSError) as exc:
                raise BusError("port", pending[0], f"the port failed ({exc})") from None
            for packet in self._reader.feed(data) if data else []:
                if not packet.ok:
                    raise BusError("checksum", pending[0], f"bad checksum in the status packet for {what}")
                if packet.id != pending[0]:
                    continue  # an echo or a straggler of an earlier transaction
                if len(packet.params) != length:
                    raise BusError("checksum", packet.id, f"status of {len(packet.params)} bytes for {what}")
                self._status_error(packet.id, packet.code)
                out[pending.pop(0)] = packet.params
                if not pending:
                    break
            if pending and time.monotonic() > deadline:
                # bytes that came while this thread was not running (a stopped process, a starved
                # thread) are read once more before the servo is called silent
                if late_look or not self._waiting(pending[0]):
                    raise BusError("timeout", pending[0], f"no status packet for {what}")
                late_look = True
                continue
            if pending and not data:
                time.sleep(POLL_S)
        return out

    def _waiting(self, servo_id: int) -> int:
        try:
            return int(self._ser.in_waiting)
        except (serial.SerialException, OSError) as exc:
            raise BusError("port", servo_id, f"the port failed ({exc})") from None

    def ping(self, servo_id: int) -> int:
        from amosctl.drivers.bus.models import model_by_number, servo_models

        self._send(encode("feetech", servo_id, PING))
        self._statuses([servo_id], 0, "ping")
        (addr,) = {m.model_number_addr for m in servo_models().values() if m.protocol == "feetech"}
        raw = self.read(servo_id, addr, 2)  # the same address on every Feetech model
        # STS words are little-endian, SCS words big-endian: the model number tells which it is
        little = int.from_bytes(raw, "little")
        return little if model_by_number("feetech", little) else int.from_bytes(raw, "big")

    def read(self, servo_id: int, address: int, length: int) -> bytes:
        self._send(encode("feetech", servo_id, READ, addr_len("feetech", address, length)))
        return self._statuses([servo_id], length, f"read of {length} bytes at {address}")[servo_id]

    def write(self, servo_id: int, address: int, data: bytes) -> None:
        self._send(encode("feetech", servo_id, WRITE, write_params("feetech", address, data)))
        self._statuses([servo_id], 0, f"write at {address}")

    def sync_write(self, address: int, length: int, data: dict[int, bytes]) -> None:
        params = sync_write_params("feetech", address, length, data)
        self._send(encode("feetech", BROADCAST_ID, SYNC_WRITE, params))

    def read_block(self, ids: list[int], address: int, length: int) -> dict[int, bytes]:
        params = addr_len("feetech", address, length) + bytes(ids)
        self._send(encode("feetech", BROADCAST_ID, SYNC_READ, params))
        return self._statuses(list(ids), length, f"sync read of {length} bytes at {address}")

    def close(self) -> None:
        with contextlib.suppress(serial.SerialException, OSError):
            self._ser.close()


def open_link(protocol: Protocol, port: str, baud: int, timeout_ms: float) -> BusLink:
    """The link of ``protocol`` on ``port``; BusError(kind="port") when it cannot be opened."""
    if protocol == "feetech":
        return FeetechLink(port, baud, timeout_ms)
    return SdkLink(protocol, port, baud, timeout_ms)
