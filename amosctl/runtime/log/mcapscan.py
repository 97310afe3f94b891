"""A bounded, validating parser of the MCAP container, for files that may be damaged or hostile.

The ``mcap`` library's readers trust the lengths a file declares (one inner length field can make them
allocate gigabytes), do not bound decompression (a 65 KB file can expand to GiB), and raise a dozen
unrelated exception types. This module parses the records itself, so that:

- no read is larger than the bytes the file actually has left, nor than ``max_record_bytes``;
- every inner length field is checked against the bytes of its own record before it is used;
- a chunk is decompressed only up to its declared ``uncompressed_size`` (itself at most
  ``max_chunk_uncompressed_bytes``) plus one byte, and must match it and its CRC exactly;
- the data-section CRC (``DataEnd``) and the summary CRC (``Footer``) are checked when present;
- every problem is a single :class:`Malformed` (byte offset + reason).

Layout reference: the MCAP specification (magic, then ``opcode u8 | length u64 | body`` records).
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from enum import IntEnum
from typing import BinaryIO

from amosctl.runtime.log.config import ReaderLimits

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")


class Op(IntEnum):
    """MCAP record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


class Malformed(Exception):
    """The file is not valid MCAP at ``offset`` (bytes from the start of the file)."""

    def __init__(self, offset: int, reason: str) -> None:
        super().__init__(reason)
        self.offset = offset
        self.reason = reason


class _Fields:
    """Reads fixed and length-prefixed fields from one record body, never past its end."""

    __slots__ = ("buf", "pos", "offset", "what")

    def __init__(self, buf: bytes | memoryview, offset: int, what: str) -> None:
        self.buf = memoryview(buf)
        self.pos = 0
        self.offset = offset
        self.what = what

    def _take(self, n: int) -> memoryview:
        if n > len(self.buf) - self.pos:
            raise Malformed(
                self.offset, f"{self.what} record declares {n} bytes but has {len(self.buf) - self.pos} left"
            )
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self._take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self._take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self._take(8))[0]

    def string(self) -> str:
        raw = self._take(self.u32())
        try:
            return str(raw, "utf-8")
        except UnicodeDecodeError:
            raise Malformed(self.offset, f"{self.what} record holds a string that is not UTF-8") from None

    def bytes32(self) -> memoryview:
        return self._take(self.u32())

    def bytes64(self) -> memoryview:
        return self._take(self.u64())

    def string_map(self) -> dict[str, str]:
        sub = _Fields(self.bytes32(), self.offset, self.what)
        out: dict[str, str] = {}
        while sub.pos < len(sub.buf):
            key = sub.string()
            out[key] = sub.string()
        return out

    def rest(self) -> memoryview:
        return self._take(len(self.buf) - self.pos)


@dataclass(frozen=True, slots=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True, slots=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True, slots=True)
class Message:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True, slots=True)
class Metadata:
    name: str
    data: dict[str, str]


@dataclass(frozen=True, slots=True)
class Record:
    """One top-level record: where it starts, its opcode and its body."""

    offset: int
    opcode: int
    body: bytes

    @property
    def end(self) -> int:
        return self.offset + _RECORD_HEAD.size + len(self.body)


def parse_schema(body: bytes | memoryview, offset: int) -> Schema:
    f = _Fields(body, offset, "schema")
    schema_id = f.u16()
    if schema_id == 0:
        raise Malformed(offset, "schema record has the reserved id 0")
    return Schema(schema_id, f.string(), f.string(), bytes(f.bytes32()))


def parse_channel(body: bytes | memoryview, offset: int) -> Channel:
    f = _Fields(body, offset, "channel")
    return Channel(f.u16(), f.u16(), f.string(), f.string(), f.string_map())


def parse_message(body: bytes | memoryview, offset: int) -> Message:
    if len(body) < _MESSAGE_HEAD.size:
        raise Malformed(offset, f"message record is {len(body)} bytes, shorter than its 22-byte header")
    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(body)
    return Message(channel_id, sequence, log_time, publish_time, bytes(body[_MESSAGE_HEAD.size :]))


def parse_metadata(body: bytes | memoryview, offset: int) -> Metadata:
    f = _Fields(body, offset, "metadata")
    return Metadata(f.string(), f.string_map())


def decompress_chunk(body: bytes | memoryview, offset: int, limits: ReaderLimits) -> bytes:
    """The records of a chunk, decompressed with a hard bound and checked against size and CRC."""
    f = _Fields(body, offset, "chunk")
    _start, _end, size, crc = _CHUNK_HEAD.unpack(f._take(_CHUNK_HEAD.size))
    compression = f.string()
    data = f.bytes64()
    if size > limits.max_chunk_uncompressed_bytes:
        raise Malformed(
            offset,
            f"chunk declares {size} uncompressed bytes, over the limit of "
            f"{limits.max_chunk_uncompressed_bytes} (max_chunk_uncompressed_bytes)",
        )
    try:
        if compression == "":
            out = bytes(data)
        elif compression == "zstd":
            import zstandard

            reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data), read_across_frames=True)
            parts: list[bytes] = []
            want = size + 1
            while want > 0:
                piece = reader.read(want)
                if not piece:
                    break
                parts.append(piece)
                want -= len(piece)
            out = b"".join(parts)
        elif compression == "lz4":
            import lz4.frame

            out = lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
        else:
            raise Malformed(offset, f"chunk uses unknown compression {compression[:20]!r}")
    except Malformed:
        raise
    except Exception as exc:  # noqa: BLE001 - zstandard.ZstdError, lz4 RuntimeError...: any corrupt chunk
        raise Malformed(
            offset, f"chunk does not decompress ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None
    if len(out) != size:
        got = f"more than {size}" if len(out) > size else f"only {len(out)}"
        raise Malformed(offset, f"chunk declares {size} uncompressed bytes but decompresses to {got}")
    if crc != 0 and zlib.crc32(out) != crc:
        raise Malformed(offset, "chunk CRC mismatch: the chunk's contents are corrupt")
    return out


def chunk_records(data: bytes, offset: int) -> Iterator[Schema | Channel | Message]:
    """The schema, channel and message records inside a decompressed chunk (others are skipped).

    ``offset`` is the chunk's file offset, used in error messages.
    """
    view = memoryview(data)
    pos = 0
    n = len(view)
    while pos < n:
        if n - pos < _RECORD_HEAD.size:
            raise Malformed(offset, "chunk ends inside a record header")
        opcode, length = _RECORD_HEAD.unpack_from(view, pos)
        pos += _RECORD_HEAD.size
        if length > n - pos:
            raise Malformed(offset, f"record inside chunk declares {length} bytes, beyond the chunk's end")
        body = view[pos : pos + length]
        pos += length
        if opcode == Op.MESSAGE:
            yield parse_message(body, offset)
        elif opcode == Op.CHANNEL:
            yield parse_channel(body, offset)
        elif opcode == Op.SCHEMA:
            yield parse_schema(body, offset)


def record_items(rec: Record, limits: ReaderLimits) -> Iterable[Schema | Channel | Message]:
    """The schemas, channels and messages a top-level record holds (a chunk decompressed); none otherwise."""
    if rec.opcode == Op.CHUNK:
        return chunk_records(decompress_chunk(rec.body, rec.offset, limits), rec.offset)
    if rec.opcode == Op.MESSAGE:
        return (parse_message(rec.body, rec.offset),)
    if rec.opcode == Op.CHANNEL:
        return (parse_channel(rec.body, rec.offset),)
    if rec.opcode == Op.SCHEMA:
        return (parse_schema(rec.body, rec.offset),)
    return ()


class MetadataBudget:
    """Parses metadata records of one pass, rejecting them once together they exceed ``limit`` bytes."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.size = 0

    def parse(self, rec: Record) -> Metadata:
        self.size += len(rec.body)
        if self.size > self.limit:
            raise Malformed(rec.offset, "metadata records exceed max_table_bytes")
        return parse_metadata(rec.body, rec.offset)


class Tables:
    """The schemas and channels defined so far in a pass over a file.

    Rejects a message on an unknown channel, a channel on an unknown schema, an id redefined differently,
    and definitions whose total size exceeds ``limit`` bytes (a few KB of compressed chunks could otherwise
    define 65535 channels of 64 MiB each). Schemas are kept as (name, encoding, CRC of data), not their data.
    """

    def __init__(self, limit: int) -> None:
        self.schemas: dict[int, tuple[str, str, int]] = {}
        self.channels: dict[int, Channel] = {}
        self.limit = limit
        self.size = 0

    def _spend(self, n: int, offset: int) -> None:
        self.size += n
        if self.size > self.limit:
            raise Malformed(
                offset, f"schema and channel definitions exceed {self.limit} bytes (max_table_bytes)"
            )

    def check(self, item: Schema | Channel | Message, offset: int) -> bool:
        """Validate ``item``; True if it is a first definition (a schema or channel not seen before)."""
        if isinstance(item, Message):
            if item.channel_id not in self.channels:
                raise Malformed(offset, f"message on unknown channel id {item.channel_id}")
            return False
        if isinstance(item, Channel):
            if item.schema_id != 0 and item.schema_id not in self.schemas:
                raise Malformed(
                    offset, f"channel {item.topic[:40]!r} refers to unknown schema id {item.schema_id}"
                )
            known = self.channels.get(item.id)
            if known is not None:
                if known != item:
                    raise Malformed(offset, f"channel id {item.id} is redefined differently")
                return False
            meta = sum(len(k) + len(v) for k, v in item.metadata.items())
            self._spend(len(item.topic) + len(item.message_encoding) + meta, offset)
            self.channels[item.id] = item
            return True
        key = (item.name, item.encoding, zlib.crc32(item.data))
        known_schema = self.schemas.get(item.id)
        if known_schema is not None:
            if known_schema != key:
                raise Malformed(offset, f"schema id {item.id} is redefined differently")
            return False
        self._spend(len(item.name) + len(item.encoding) + 16, offset)
        self.schemas[item.id] = key
        return True


def _read_exact(f: BinaryIO, n: int, offset: int) -> bytes:
    data = f.read(n)
    if len(data) != n:
        raise Malformed(offset, f"file ends after {len(data)} of {n} bytes (truncated)")
    return data


def outer_records(f: BinaryIO, size: int, limits: ReaderLimits) -> Iterator[Record]:
    """Every top-level record of the file in order, checked for framing, magic and CRCs.

    Ends after the footer and the closing magic; raises :class:`Malformed` at the first problem
    (records before it were valid and have been yielded).
    """
    f.seek(0)
    if size < len(MAGIC) or _read_exact(f, len(MAGIC), 0) != MAGIC:
        raise Malformed(0, "not an MCAP file (wrong magic bytes)")
    data_crc = zlib.crc32(MAGIC)
    in_summary = False
    summary_crc = 0
    summary_start = 0
    offset = len(MAGIC)
    while True:
        if offset == size:
            raise Malformed(offset, "file ends without a footer (truncated, or the run did not finish)")
        if size - offset < _RECORD_HEAD.size:
            raise Malformed(offset, "file ends inside a record header (truncated)")
        head = _read_exact(f, _RECORD_HEAD.size, offset)
        opcode, length = _RECORD_HEAD.unpack(head)
        if length > limits.max_record_bytes:
            raise Malformed(
                offset,
                f"record (opcode {opcode:#04x}) declares {length} bytes, over the limit of "
                f"{limits.max_record_bytes} (max_record_bytes)",
            )
        if length > size - offset - _RECORD_HEAD.size:
            raise Malformed(
                offset,
                f"record (opcode {opcode:#04x}) declares {length} bytes but only "
                f"{size - offset - _RECORD_HEAD.size} remain (truncated)",
            )
        body = _read_exact(f, length, offset)
        record = Record(offset, opcode, body)
        if opcode == Op.FOOTER:
            ff = _Fields(body, offset, "footer")
            footer_start, _summary_offset_start, footer_crc = ff.u64(), ff.u64(), ff.u32()
            if not in_summary:
                raise Malformed(offset, "footer without a preceding DataEnd record")
            if footer_start not in (0, summary_start):
                raise Malformed(
                    offset, f"footer says the summary starts at {footer_start}, not {summary_start}"
                )
            summary_crc = zlib.crc32(head + body[:16], summary_crc)
            if footer_crc != 0 and footer_crc != summary_crc:
                raise Malformed(offset, "summary CRC mismatch: the summary section is corrupt")
            end = record.end
            if size - end != len(MAGIC) or _read_exact(f, len(MAGIC), end) != MAGIC:
                raise Malformed(end, "footer is not followed by the closing magic and the end of the file")
            yield record
            return
        if in_summary:
            summary_crc = zlib.crc32(head, summary_crc)
            summary_crc = zlib.crc32(body, summary_crc)
        elif opcode == Op.DATA_END:
            expected = _Fields(body, offset, "DataEnd").u32()
            if expected != 0 and expected != data_crc:
                raise Malformed(offset, "data section CRC mismatch: some record before this point is corrupt")
            in_summary = True
            summary_start = record.end
        else:
            if offset == len(MAGIC) and opcode != Op.HEADER:
                raise Malformed(offset, "the first record is not a Header")
            data_crc = zlib.crc32(head, data_crc)
            data_crc = zlib.crc32(body, data_crc)
        yield record
        offset = record.end
