"""Image dimensions from the file's own header, read before any decoder allocates the pixels.

OpenCV allocates the full image a header declares: a 69-byte PNG that claims 65535 x 65535 px makes it
fail with ``cv2.error``, an 875 KB PNG of 30000 x 30000 px costs 5.4 GB (docs/limits.md#images). So the
terrain classifier reads the header of every format it accepts itself, from bytes already in memory and
within fixed bounds (a header, or a walk over at most :data:`MAX_JPEG_SEGMENTS` JPEG segments), and lets
OpenCV decode only an image of a known format whose declared size is under the cap. A format it does not
recognise by its leading bytes is refused too: OpenCV would otherwise pick some decoder by content.

Sources: the PNG specification (IHDR), ITU T.81 (JPEG markers and SOFn), the BMP DIB headers, TIFF 6.0
(IFD entries 256/257), the WebP container (VP8, VP8L, VP8X chunks), and Netpbm (P1..P6 headers).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

MAX_JPEG_SEGMENTS = 4096
"""Most JPEG marker segments walked looking for the frame header (real files have under 20)."""

_SOF_MARKERS = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})


class ImageHeaderError(ValueError):
    """The bytes are not an image of a supported format, or its header is damaged."""


@dataclass(frozen=True, slots=True)
class ImageHeader:
    """What an image's header declares."""

    format: str
    width: int
    height: int

    @property
    def pixels(self) -> int:
        return self.width * self.height


def read_header(data: bytes) -> ImageHeader:
    """The format and declared size of the image in ``data``; raises ImageHeaderError otherwise."""
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return _png(data)
    if data.startswith(b"\xff\xd8"):
        return _jpeg(data)
    if data.startswith(b"BM"):
        return _bmp(data)
    if data[:4] in (b"II*\x00", b"MM\x00*"):
        return _tiff(data)
    if data.startswith(b"RIFF") and data[8:12] == b"WEBP":
        return _webp(data)
    if len(data) >= 2 and data[0:1] == b"P" and data[1:2] in b"123456":
        return _pnm(data)
    raise ImageHeaderError("not a supported image format (PNG, JPEG, BMP, TIFF, WebP, PNM)")


def _need(data: bytes, end: int, what: str) -> None:
    if len(data) < end:
        raise ImageHeaderError(f"truncated {what} header")


def _sized(fmt: str, width: int, height: int) -> ImageHeader:
    if width <= 0 or height <= 0:
        raise ImageHeaderError(f"{fmt} header declares {width} x {height} px")
    return ImageHeader(fmt, width, height)


def _png(data: bytes) -> ImageHeader:
    _need(data, 24, "PNG")
    if data[12:16] != b"IHDR":
        raise ImageHeaderError("PNG without IHDR first")
    width, height = struct.unpack(">II", data[16:24])
    return _sized("PNG", width, height)


def _jpeg(data: bytes) -> ImageHeader:
    pos = 2
    for _ in range(MAX_JPEG_SEGMENTS):
        while pos < len(data) and data[pos] == 0xFF and pos + 1 < len(data) and data[pos + 1] == 0xFF:
            pos += 1  # fill bytes before a marker
        _need(data, pos + 4, "JPEG")
        if data[pos] != 0xFF:
            raise ImageHeaderError("JPEG marker expected")
        marker = data[pos + 1]
        if marker in (0x01, *range(0xD0, 0xD8)):  # TEM, RSTn: no length
            pos += 2
            continue
        if marker in (0xD9, 0xDA):
            raise ImageHeaderError("JPEG without a frame header before its scan")
        length = struct.unpack(">H", data[pos + 2 : pos + 4])[0]
        if length < 2:
            raise ImageHeaderError("JPEG segment length < 2")
        if marker in _SOF_MARKERS:
            _need(data, pos + 9, "JPEG frame")
            height, width = struct.unpack(">HH", data[pos + 5 : pos + 9])
            return _sized("JPEG", width, height)  # height 0 (set later by DNL): refused
        pos += 2 + length
    raise ImageHeaderError(f"JPEG without a frame header in its first {MAX_JPEG_SEGMENTS} segments")


def _bmp(data: bytes) -> ImageHeader:
    _need(data, 18, "BMP")
    dib = struct.unpack("<I", data[14:18])[0]
    if dib == 12:
        _need(data, 22, "BMP")
        width, height = struct.unpack("<HH", data[18:22])
    elif dib >= 40:
        _need(data, 26, "BMP")
        width, height = struct.unpack("<ii", data[18:26])
        height = abs(height)  # negative: rows stored top-down
    else:
        raise ImageHeaderError(f"BMP with an unknown header size {dib}")
    return _sized("BMP", width, height)


def _tiff(data: bytes) -> ImageHeader:
    order = "<" if data[:2] == b"II" else ">"
    _need(data, 8, "TIFF")
    ifd = struct.unpack(order + "I", data[4:8])[0]
    _need(data, ifd + 2, "TIFF")
    count = struct.unpack(order + "H", data[ifd : ifd + 2])[0]
    _need(data, ifd + 2 + 12 * count, "TIFF")
    values: dict[int, int] = {}
    for i in range(count):
        at = ifd + 2 + 12 * i
        tag, kind, n = struct.unpack(order + "HHI", data[at : at + 8])
        if n != 1 or kind not in (3, 4):
            continue
        raw = data[at + 8 : at + 12]
        values[tag] = struct.unpack(order + ("H" if kind == 3 else "I"), raw[: 2 if kind == 3 else 4])[0]
    if 256 not in values or 257 not in values:
        raise ImageHeaderError("TIFF without ImageWidth/ImageLength in its first directory")
    width, height = values[256], values[257]
    # a tile may pad the image only up to the next multiple of 16 px; a larger one would make the
    # decoder allocate beyond the image's own size
    if values.get(322, 0) > -(-width // 16) * 16 or values.get(323, 0) > -(-height // 16) * 16:
        raise ImageHeaderError("TIFF tiles larger than the image")
    return _sized("TIFF", width, height)


def _webp(data: bytes) -> ImageHeader:
    _need(data, 30, "WebP")
    chunk = data[12:16]
    if chunk == b"VP8X":
        width = 1 + int.from_bytes(data[24:27], "little")
        height = 1 + int.from_bytes(data[27:30], "little")
    elif chunk == b"VP8 ":
        if data[23:26] != b"\x9d\x01\x2a":
            raise ImageHeaderError("WebP VP8 without its start code")
        width, height = (v & 0x3FFF for v in struct.unpack("<HH", data[26:30]))
    elif chunk == b"VP8L":
        if data[20] != 0x2F:
            raise ImageHeaderError("WebP VP8L without its signature")
        bits = int.from_bytes(data[21:25], "little")
        width, height = 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)
    else:
        raise ImageHeaderError(f"WebP with an unknown first chunk {chunk!r}")
    return _sized("WebP", width, height)


def _pnm(data: bytes) -> ImageHeader:
    numbers: list[int] = []
    pos, end = 2, min(len(data), 4096)  # a Netpbm header with comments; real ones are a few bytes
    while len(numbers) < 2:
        while pos < end and data[pos : pos + 1] in (b" ", b"\t", b"\r", b"\n", b"\v", b"\f", b"#"):
            if data[pos : pos + 1] == b"#":
                newline = data.find(b"\n", pos, end)
                pos = end if newline < 0 else newline
            pos += 1
        start = pos
        while pos < end and data[pos : pos + 1].isdigit():
            pos += 1
        if pos == start or pos - start > 9:
            raise ImageHeaderError("PNM header without its width and height")
        numbers.append(int(data[start:pos]))
    return _sized("PNM", numbers[0], numbers[1])


def check_size(header: ImageHeader, max_pixels: int) -> None:
    """Refuse an image whose declared pixel count is over ``max_pixels``."""
    if header.pixels > max_pixels:
        raise ImageHeaderError(
            f"{header.format} of {header.width} x {header.height} px is over the {max_pixels} px cap "
            "(docs/limits.md#images)"
        )
