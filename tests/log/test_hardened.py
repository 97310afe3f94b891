"""The hardened reader on truncated, bit-flipped and hostile files: only LogError, bounded memory."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amosctl.runtime.log import LogError, ReaderLimits, open_log
from amosctl.runtime.log.reader import RecordedFrame

MAGIC = b"\x89MCAP0\r\n"


def _read_all(path: Path, salvage: bool = False) -> list:
    reader = open_log(path, salvage=salvage)
    steps = list(reader.steps())
    list(reader.events())
    list(reader.frames())
    reader.summary()
    return steps


def _assert_prefix_of_original(steps: list, logdata) -> None:
    """Whatever a damaged file yields must be the original's first steps, value for value."""
    for i, rec in enumerate(steps):
        assert rec.step == i
        _s, command, snap = logdata.make_step(i)
        assert logdata.same_bits(rec.command.values, command.values)
        assert logdata.same_bits(list(rec.snapshot.values()), snap)


# ------------------------------------------------------------------ truncation


@pytest.mark.slow
def test_truncated_files(small_log: Path, tmp_path: Path, logdata) -> None:
    data = small_log.read_bytes()
    cuts = sorted(
        {0, 1, 7, 8, 9, 20, 100, *range(200, len(data), len(data) // 37), len(data) - 8, len(data) - 1}
    )
    salvaged = []
    for cut in cuts:
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        with pytest.raises(LogError) as err:
            _read_all(path)
        assert str(path) in str(err.value)
        try:
            steps = _read_all(path, salvage=True)
        except LogError as exc:  # too short to even hold the run metadata
            assert cut < 2000, exc
            continue
        _assert_prefix_of_original(steps, logdata)
        salvaged.append(len(steps))
    # later cuts keep more, and a cut just before the end keeps everything
    assert salvaged == sorted(salvaged) and salvaged[-1] == 400 and salvaged[0] < 50


def test_truncated_active_file_message_suggests_recover(small_log: Path, tmp_path: Path) -> None:
    path = tmp_path / "run.mcap.active"
    path.write_bytes(small_log.read_bytes()[:-5000])
    with pytest.raises(LogError, match="amosctl recover"):
        open_log(path)


# ------------------------------------------------------------------ bit flips / corruption


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_bit_flips_raise_only_log_error(
    small_log: Path, tmp_path: Path, logdata, data: st.DataObject
) -> None:
    raw = bytearray(small_log.read_bytes())
    flips = data.draw(
        st.lists(
            st.tuples(st.integers(0, len(raw) - 1), st.integers(0, 7)),
            min_size=1,
            max_size=4,
            unique_by=lambda f: f[0],
        )
    )
    for pos, bit in flips:
        raw[pos] ^= 1 << bit
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(raw))
    # every byte of the file is covered by a CRC or the framing: strict reading must refuse the file
    with pytest.raises(LogError):
        _read_all(path)
    try:
        steps = _read_all(path, salvage=True)
    except LogError:
        return
    _assert_prefix_of_original(steps, logdata)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pos=st.floats(0, 1), junk=st.binary(min_size=1, max_size=64))
def test_overwritten_ranges_raise_only_log_error(
    small_log: Path, tmp_path: Path, pos: float, junk: bytes
) -> None:
    raw = bytearray(small_log.read_bytes())
    at = int(pos * (len(raw) - len(junk)))
    if raw[at : at + len(junk)] == junk:
        return
    raw[at : at + len(junk)] = junk
    path = tmp_path / "junk.mcap"
    path.write_bytes(bytes(raw))
    with pytest.raises(LogError):
        _read_all(path)


def test_not_a_log(tmp_path: Path) -> None:
    for name, content in (("empty.mcap", b""), ("text.mcap", b"hello world\n" * 10)):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(LogError, match="not an MCAP file"):
            open_log(tmp_path / name)
    with pytest.raises(LogError, match="no such log file"):
        open_log(tmp_path / "missing.mcap")
    with pytest.raises(LogError, match="directory"):
        open_log(tmp_path)


# ------------------------------------------------------------------ crafted files


def rec(opcode: int, body: bytes, length: int | None = None) -> bytes:
    return struct.pack("<BQ", opcode, len(body) if length is None else length) + body


def s(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def smap(d: dict[str, str]) -> bytes:
    inner = b"".join(s(k) + s(v) for k, v in d.items())
    return struct.pack("<I", len(inner)) + inner


HEADER = rec(0x01, s("") + s("crafted"))
RUN_META = rec(0x0C, s("amosctl.run") + smap({"log_format": "1"}))
SCHEMA = rec(0x03, struct.pack("<H", 1) + s("amos.Sensors") + s("jsonschema") + struct.pack("<I", 2) + b"{}")
CHANNEL = rec(0x04, struct.pack("<HH", 1, 1) + s("/amos/sensors") + s("json") + smap({}))


def chunk(
    records: bytes, compression: str = "", declared: int | None = None, crc: int | None = None
) -> bytes:
    data = zstandard.ZstdCompressor().compress(records) if compression == "zstd" else records
    size = len(records) if declared is None else declared
    body = struct.pack("<QQQI", 0, 0, size, zlib.crc32(records) if crc is None else crc)
    body += s(compression) + struct.pack("<Q", len(data)) + data
    return rec(0x06, body)


def mcap_file(*records: bytes) -> bytes:
    """A complete file around ``records`` (DataEnd + Footer with CRCs zero, i.e. not checked)."""
    return (
        MAGIC + HEADER + RUN_META + b"".join(records) + rec(0x0F, b"\0" * 4) + rec(0x02, b"\0" * 20) + MAGIC
    )


def message(payload: bytes, channel: int = 1) -> bytes:
    return rec(0x05, struct.pack("<HIQQ", channel, 0, 0, 0) + payload)


def test_crafted_file_is_readable_when_sane(tmp_path: Path) -> None:
    """Control: the crafting helpers make a file the reader accepts, so the failures below are the attack."""
    ok = {"step": 0, "t": 0.0, "sensor_t": 0.0, "current_a": None, "joint_angles": None}
    ok |= {"foot_contact": [1.0] * 6, "ultrasonic": [0.0] * 2, "ir": [0.0] * 6, "inclinometer_deg": [0, 0]}
    ok |= {"light": [0.5] * 3}
    path = tmp_path / "sane.mcap"
    path.write_bytes(mcap_file(chunk(SCHEMA + CHANNEL + message(json.dumps(ok).encode()), "zstd")))
    summary = open_log(path).summary()
    assert summary.topics == {"/amos/sensors": 1} and summary.complete


HOSTILE = {
    "record length 2^63": mcap_file(rec(0x05, b"\0" * 30, length=1 << 63)),
    "record length 3 GiB": mcap_file(rec(0x05, b"\0" * 30, length=3 << 30)),
    "record length past EOF": mcap_file(rec(0x05, b"\0" * 30, length=10_000)),
    "message shorter than its header": mcap_file(SCHEMA, CHANNEL, rec(0x05, b"\0" * 5)),
    "schema data length 4 GiB": mcap_file(
        rec(0x03, struct.pack("<H", 1) + s("x") + s("jsonschema") + struct.pack("<I", 0xFFFFFFFF) + b"{}")
    ),
    "string length 4 GiB": mcap_file(
        rec(0x04, struct.pack("<HH", 1, 0) + struct.pack("<I", 0xFFFFFFF0) + b"x")
    ),
    "chunk data length 2^62": mcap_file(
        rec(0x06, struct.pack("<QQQI", 0, 0, 10, 0) + s("") + struct.pack("<Q", 1 << 62) + b"x" * 10)
    ),
    "chunk declares 1 TiB": mcap_file(chunk(SCHEMA, "zstd", declared=1 << 40)),
    "chunk with bad CRC": mcap_file(chunk(SCHEMA + CHANNEL, "zstd", crc=12345)),
    "chunk with unknown compression": mcap_file(chunk(SCHEMA, "brotli")),
    "chunk inner record past its end": mcap_file(chunk(rec(0x03, b"\0" * 8, length=1 << 40))),
    "message on unknown channel": mcap_file(chunk(SCHEMA + CHANNEL + message(b"{}", channel=9))),
    "channel with unknown schema": mcap_file(
        chunk(rec(0x04, struct.pack("<HH", 1, 7) + s("/amos/sensors") + s("json") + smap({})))
    ),
    "JSON nesting bomb": mcap_file(chunk(SCHEMA + CHANNEL + message(b"[" * 200_000 + b"]" * 200_000))),
    "payload not JSON": mcap_file(chunk(SCHEMA + CHANNEL + message(b"\xff\xfe garbage"))),
    "payload with wrong types": mcap_file(chunk(SCHEMA + CHANNEL + message(b'{"step": "zero", "t": []}'))),
    "footer not at the end": mcap_file() + b"trailing",
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_files_raise_log_error(tmp_path: Path, name: str) -> None:
    path = tmp_path / "hostile.mcap"
    path.write_bytes(HOSTILE[name])
    with pytest.raises(LogError) as err:
        _read_all(path)
    assert str(path) in str(err.value)
    salvaged = open_log(path, salvage=True)  # salvage mode: stops and reports instead
    assert list(salvaged.steps()) == []
    assert salvaged.damage is not None


def test_record_limit_is_checked_before_allocation(tmp_path: Path) -> None:
    # a 1 MiB record is over a 64 KiB limit: refused from its header, with the limit named
    path = tmp_path / "big.mcap"
    path.write_bytes(mcap_file(rec(0x0C, s("x") + s("y" * (1 << 20)))))
    with pytest.raises(LogError, match="over the limit of 65536"):
        open_log(path, limits=ReaderLimits(max_record_bytes=1 << 16))


ZSTD_BOMB_RSS = textwrap.dedent(
    """
    import sys
    from amosctl.runtime.log import LogError, open_log

    def peak_kb():
        # VmHWM belongs to this process image; ru_maxrss would carry over the parent's peak across exec
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmHWM"))

    before = peak_kb()
    for mode in (False, True):
        try:
            reader = open_log(sys.argv[1], salvage=mode)
            print("steps", len(list(reader.steps())), "damage", reader.damage)
        except LogError as exc:
            print("LogError", exc)
    after = peak_kb()
    print("RSS_KB", before, after)
    """
)


@pytest.mark.parametrize("declared_mib", [1, 64])
def test_zstd_bomb_stays_within_bounded_memory(tmp_path: Path, declared_mib: int) -> None:
    """A ~100 KB file whose chunk inflates to 1 GiB (declared 1 or 64 MiB): refused, peak RSS small."""
    cctx = zstandard.ZstdCompressor(level=1)
    comp = cctx.compressobj()
    zeros = bytes(1 << 20)
    data = b"".join(comp.compress(zeros) for _ in range(1024)) + comp.flush()
    assert len(data) < 200_000
    body = struct.pack("<QQQI", 0, 0, declared_mib << 20, 0) + s("zstd") + struct.pack("<Q", len(data)) + data
    path = tmp_path / "bomb.mcap"
    path.write_bytes(mcap_file(rec(0x06, body)))
    out = subprocess.run(
        [sys.executable, "-c", ZSTD_BOMB_RSS, str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    assert "LogError" in out and "decompresses to more than" in out
    assert "damage Damage(" in out
    before_kb, after_kb = (int(x) for x in out.split("RSS_KB")[1].split())
    # decompression stops at the declared size + 1 byte (<= 64 MiB); the whole bomb would need 1 GiB
    assert after_kb - before_kb < 2 * (declared_mib << 10) + 20_000, out
    if declared_mib == 64:  # control: the measurement does see a 64 MiB buffer
        assert after_kb - before_kb > 40_000, out


def test_hostile_camera_frame_is_refused_before_decoding() -> None:
    # a JPEG header declaring 60000 x 60000 pixels (3.6 Gpx; decoding would need ~10 GB)
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, 60000, 60000, 1) + b"\x01\x11\x00"
    frame = RecordedFrame(t=0.0, stamp=0.0, frame_id="c", format="jpeg", data=b"\xff\xd8" + sof + b"\xff\xd9")
    with pytest.raises(LogError, match="60000x60000"):
        frame.decode()
    garbage = RecordedFrame(
        t=0.0, stamp=0.0, frame_id="c", format="jpeg", data=np.arange(50, dtype=np.uint8).tobytes()
    )
    with pytest.raises(LogError, match="not a readable"):
        garbage.decode()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tail=st.binary(max_size=400), opcode=st.integers(0, 255), length=st.integers(0, 2**64 - 1))
def test_random_records_after_a_valid_start(tmp_path: Path, tail: bytes, opcode: int, length: int) -> None:
    """Arbitrary record headers and bytes after a valid header: strict raises LogError, salvage reports."""
    path = tmp_path / "random.mcap"
    path.write_bytes(MAGIC + HEADER + RUN_META + struct.pack("<BQ", opcode, length) + tail)
    with pytest.raises(LogError):
        _read_all(path)
    reader = open_log(path, salvage=True)
    list(reader.steps())
    list(reader.events())
    assert reader.damage is not None and not reader.complete


def test_definitions_are_budgeted(tmp_path: Path) -> None:
    """Many large channel definitions (cheap to compress) hit max_table_bytes instead of filling memory."""
    channels = b"".join(
        rec(0x04, struct.pack("<HH", i, 1) + s(f"/t{i}") + s("json") + smap({"k": "v" * 1000}))
        for i in range(1, 40)
    )
    path = tmp_path / "tables.mcap"
    path.write_bytes(mcap_file(chunk(SCHEMA + channels, "zstd")))
    assert open_log(path).summary().topics == {}  # within the default budget: accepted
    with pytest.raises(LogError, match="max_table_bytes"):
        list(open_log(path, limits=ReaderLimits(max_table_bytes=8 << 10)).records())


MANY_MESSAGES_RSS = textwrap.dedent(
    """
    import sys
    from amosctl.runtime.log import open_log

    def peak_kb():
        # VmHWM belongs to this process image; ru_maxrss would carry over the parent's peak across exec
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmHWM"))

    before = peak_kb()
    summary = open_log(sys.argv[1]).summary()
    after = peak_kb()
    print(summary.topics["/amos/sensors"], after - before)
    """
)


@pytest.mark.slow
def test_chunk_of_tiny_messages_is_streamed(tmp_path: Path) -> None:
    """A 60 MiB chunk of 2 million empty messages: iterated one at a time, not materialised (~250 MB)."""
    n = 2_000_000
    one = message(b"")
    records = SCHEMA + CHANNEL + one * n
    assert len(records) < 64 << 20
    path = tmp_path / "tiny.mcap"
    path.write_bytes(mcap_file(chunk(records, "zstd")))
    del records
    out = subprocess.run(
        [sys.executable, "-c", MANY_MESSAGES_RSS, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout.split()
    assert int(out[0]) == n
    # the decompressed chunk (~60 MiB) is the only large allocation; 2M message objects would be ~250 MB more
    assert 40_000 < int(out[1]) < 120_000, out
