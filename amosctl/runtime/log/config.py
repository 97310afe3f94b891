"""The tunable numbers of the log layer: how logs are written and the limits a log reader enforces.

Both models are plain pydantic configs (``STRICT``: unknown keys are errors), so a profile may embed them
(e.g. a ``[log]`` table) and every number lives here once, with its unit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, Field

from amosctl.tomlconfig import STRICT

if TYPE_CHECKING:
    from mcap.writer import CompressionType

Compression = Literal["zstd", "lz4", "none"]
"""Chunk compression of a written log; :meth:`LogConfig.mcap_compression` maps it to the mcap writer's."""


class LogConfig(BaseModel):
    """How :class:`~amosctl.runtime.log.writer.LogWriter` writes a log."""

    model_config = STRICT

    flush_interval_s: float = Field(
        1.0,
        gt=0.0,
        le=60.0,
        description=(
            "close the current chunk and hand it to the OS at least this often, in log time; a killed run "
            "loses at most about this much, shorter costs file size (docs/logging.md#crash-safety) (s)"
        ),
    )
    chunk_size_bytes: int = Field(
        1 << 20,
        ge=4096,
        le=16 << 20,
        description="uncompressed size at which a chunk is closed even before the flush interval (bytes)",
    )
    compression: Compression = Field(
        "zstd", description="chunk compression (zstd: smallest files; lz4: fastest; none)"
    )
    frame_format: Literal["jpeg", "png"] = Field(
        "jpeg", description="encoding of camera frames (foxglove.CompressedImage.format)"
    )
    jpeg_quality: int = Field(90, ge=1, le=100, description="JPEG quality of camera frames, 1-100")

    def mcap_compression(self) -> CompressionType:
        """``compression`` as the mcap writer's enum: the one map from setting to codec, shared by the
        writer and by recovery (mcap is imported here, not at module load, so the config stays light)."""
        from mcap.writer import CompressionType

        names = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        return names[self.compression]


class ReaderLimits(BaseModel):
    """Bounds the hardened reader enforces before it allocates anything a file asks for."""

    model_config = STRICT

    max_record_bytes: int = Field(
        64 << 20,
        ge=1 << 10,
        le=1 << 30,
        description="largest MCAP record (compressed chunk, metadata, ...) the reader will load (bytes)",
    )
    max_chunk_uncompressed_bytes: int = Field(
        64 << 20,
        ge=1 << 10,
        le=1 << 30,
        description="largest uncompressed chunk the reader will decompress; stops zip bombs (bytes)",
    )
    max_table_bytes: int = Field(
        16 << 20,
        ge=1 << 10,
        le=1 << 30,
        description="total size of metadata, schema and channel definitions the reader keeps (bytes)",
    )
    max_frame_pixels: int = Field(
        4096 * 4096,
        ge=1,
        le=1 << 28,
        description="largest camera frame (width x height) the reader will decode (px)",
    )
