"""Hostile images: a header that inflates the pixel count is refused before OpenCV allocates
(docs/limits.md#images). classify-terrain reports the file, train-terrain names it and skips it."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_helpers import run_amosctl
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.limits import MAX_IMAGE_PIXELS
from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain import dataset, imagehead


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png_claiming(width: int, height: int, idat: bytes = b"", gray: bool = False) -> bytes:
    """A PNG whose IHDR claims ``width`` x ``height`` px (RGB, or 8-bit gray), with the given IDAT."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0 if gray else 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")


def real_png(width: int, height: int, gray: bool = False) -> bytes:
    """A valid, highly compressible black PNG of ``width`` x ``height`` px (RGB, or gray).

    The deflate stream is one compressed block of rows after a full flush (which resets the compressor's
    history, so the same bytes decode the same wherever they sit), repeated, with the true Adler-32.
    """
    row = 1 + (1 if gray else 3) * width  # filter byte + samples
    rows_per_block = max(1, 4_000_000 // row)
    block_raw = b"\x00" * row * rows_per_block
    comp = zlib.compressobj(9)
    head = comp.compress(block_raw) + comp.flush(zlib.Z_FULL_FLUSH)
    again = comp.compress(block_raw) + comp.flush(zlib.Z_FULL_FLUSH)
    blocks, rest = divmod(height, rows_per_block)
    tail_raw = block_raw[: rest * row]
    tail = comp.compress(tail_raw) + comp.flush(zlib.Z_SYNC_FLUSH)
    adler = 1
    for _ in range(blocks):
        adler = zlib.adler32(block_raw, adler)
    adler = zlib.adler32(tail_raw, adler)
    # final empty stored block, then the Adler-32 of everything
    idat = head + again * (blocks - 1) + tail + b"\x01\x00\x00\xff\xff" + struct.pack(">I", adler)
    return png_claiming(width, height, idat, gray)


TINY_HUGE_PNG = png_claiming(65535, 65535, zlib.compress(b""))


@pytest.mark.slow
def test_tiny_png_claiming_65535_squared(tmp_path: Path) -> None:
    path = tmp_path / "huge.png"
    path.write_bytes(TINY_HUGE_PNG)
    assert len(TINY_HUGE_PNG) < 80
    proc = run_amosctl("classify-terrain", str(path), "--json", flat_stderr=True)
    assert "Traceback" not in proc.stderr and "cv2.error" not in proc.stderr
    assert proc.returncode == 1, proc.stderr
    entry = json.loads(proc.stdout)[0]
    assert "65535 x 65535" in entry["error"] and str(MAX_IMAGE_PIXELS) in entry["error"]


PEAK_KB = """
def peak_kb():
    # VmHWM: this program's own peak. ru_maxrss is no use in a child: Linux keeps it across exec, so a
    # child of a large test process reports the parent's size.
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
"""

_PEAK = (
    PEAK_KB
    + """
import sys, time
from amosctl.terrain import dataset
t = time.monotonic()
try:
    dataset.read_image(sys.argv[1])
    print("decoded")
except ValueError as exc:
    print("refused", exc)
print(time.monotonic() - t, peak_kb())
"""
)


@pytest.mark.slow
def test_30000_squared_png_refused_in_bounded_memory_and_time(tmp_path: Path) -> None:
    path = tmp_path / "big.png"
    path.write_bytes(real_png(30000, 30000, gray=True))
    assert path.stat().st_size < 900_000  # 875 KB
    out = subprocess.run(
        [sys.executable, "-c", _PEAK, str(path)], capture_output=True, text=True, check=True, timeout=120
    ).stdout.splitlines()
    assert out[0].startswith("refused") and "30000 x 30000" in out[0]
    seconds, peak_kb = map(float, out[1].split())
    assert seconds < 1.0
    assert peak_kb < 400_000  # the interpreter, NumPy and OpenCV; the decoded image would be 2.7 GB


def test_image_just_under_the_cap_still_decodes(tmp_path: Path) -> None:
    path = tmp_path / "ok.png"
    path.write_bytes(real_png(320, 240))
    assert dataset.read_image(path, max_pixels=320 * 240).shape == (240, 320, 3)
    with pytest.raises(ValueError, match="over the"):
        dataset.read_image(path, max_pixels=320 * 240 - 1)


def test_every_accepted_format_has_its_header_read() -> None:
    img = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    for ext in (".png", ".jpg", ".bmp", ".tif", ".webp", ".ppm", ".pgm", ".pbm"):
        ok, buf = cv2.imencode(ext, img if ext not in (".pgm", ".pbm") else img[:, :, 0])
        assert ok
        head = imagehead.read_header(buf.tobytes())
        assert (head.width, head.height) == (160, 120), ext


@pytest.mark.slow
def test_train_terrain_names_and_skips_an_oversized_image(tmp_path: Path, texture_set, dataset_writer):
    images, labels = texture_set(8, 900)
    data = dataset_writer(tmp_path / "data", images, labels)
    (data / "rough" / "huge.png").write_bytes(TINY_HUGE_PNG)
    (tmp_path / "small.toml").write_text(
        "[training]\ndescriptors_per_image = 80\nkmeans_n_init = 1\nc_grid = [1.0]\ngamma_grid = [1.0]\n"
        "min_images_per_class = 6\n"
    )
    out = tmp_path / "t.skops"
    proc = run_amosctl(
        "train-terrain", str(data), "--out", str(out), "--vocab", "20", "--cv", "2",
        "--config", str(tmp_path / "small.toml"), "--json", flat_stderr=True, columns=400,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert [Path(u["image"]).name for u in report["unreadable"]] == ["huge.png"]
    assert report["images_per_class"] == dict.fromkeys(TERRAIN_CLASSES, 8)
    assert "huge.png" in proc.stderr


_MAGICS = [b"\x89PNG\r\n\x1a\n", b"\xff\xd8", b"\xff\xd8\xff\xc0\x00\x11\x08", b"BM", b"II*\x00", b"MM\x00*",
           b"RIFF\x00\x00\x00\x00WEBPVP8X", b"P6", b"P5 "]  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(magic=st.sampled_from(_MAGICS), rest=st.binary(max_size=300))
def test_arbitrary_header_bytes_never_crash_and_stay_under_the_cap(magic: bytes, rest: bytes) -> None:
    data = magic + rest
    try:
        head = imagehead.read_header(data)
        imagehead.check_size(head, MAX_IMAGE_PIXELS)
    except imagehead.ImageHeaderError:
        return
    assert 0 < head.pixels <= MAX_IMAGE_PIXELS


def test_decoding_arbitrary_headers_stays_within_bounded_memory(tmp_path: Path) -> None:
    """Random headers through the whole read_image path in a child limited to 3 GB of address space
    (OpenCV's threads reserve some): an allocation past the cap would fail there as a non-ValueError,
    and the peak resident memory stays small."""
    script = (
        PEAK_KB
        + f"""
import random, resource, sys
resource.setrlimit(resource.RLIMIT_AS, ({3 << 30}, {3 << 30}))
from amosctl.terrain import dataset
magics = {_MAGICS!r}
rng = random.Random(7)
for n in range(400):
    data = rng.choice(magics) + bytes(rng.randrange(256) for _ in range(rng.randrange(200)))
    path = {str(tmp_path)!r} + "/x.img"
    open(path, "wb").write(data)
    try:
        image = dataset.read_image(path)
    except ValueError:
        continue
    assert image.shape[0] * image.shape[1] <= {MAX_IMAGE_PIXELS}
print("ok", peak_kb())
"""
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("ok")
    assert int(proc.stdout.split()[1]) < 600_000
