"""Salvaging a log whose run did not finish (no footer: killed, crashed, disk full) or that is damaged.

:func:`recover` reads the broken file with the hardened parser, keeps every record up to the first problem
(the usual one: the chunk that was still being written when the process died), and writes them into a fresh,
complete log with summary and indexes. It stops at the first problem rather than skipping over it: past a
damaged record the framing cannot be trusted.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from amosctl import __version__
from amosctl.outputs import RECOVERED_LOG, check_output, exclusive_temp, inode_of, replace_atomically
from amosctl.runtime.log.config import LogConfig, ReaderLimits
from amosctl.runtime.log.errors import LogError
from amosctl.runtime.log.mcapscan import (
    Channel,
    Malformed,
    Message,
    MetadataBudget,
    Op,
    Schema,
    Tables,
    outer_records,
    record_items,
)
from amosctl.runtime.log.schemas import LOG_START_KEY, RUN_METADATA, TOPIC_CONTROLLER

RECOVER_METADATA = "amosctl.recover"
"""Metadata record added to a recovered log: where it came from and what was dropped."""


@dataclass(frozen=True, slots=True)
class RecoveryReport:
    """What :func:`recover` salvaged. Times are log times in seconds since run start."""

    input: str
    output: str
    input_complete: bool
    """True if the input already had a valid footer (nothing was lost)."""
    messages: int
    steps: int
    """Complete steps (a step's controller message is its last, so this counts those)."""
    metadata_records: int
    last_good_t: float | None
    bytes_total: int
    bytes_kept: int
    bytes_dropped: int
    damage_offset: int | None
    damage: str | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def recover(
    broken: Path,
    out: Path,
    *,
    config: LogConfig | None = None,
    limits: ReaderLimits | None = None,
    force: bool = False,
    option: str | None = None,
) -> RecoveryReport:
    """Copy every valid record of ``broken``, up to the first damage, into a new complete log at ``out``.

    Salvage stops at the first bad record: past it the framing cannot be trusted. ``out`` is checked by
    :func:`amosctl.outputs.check_output` (an existing amosctl log is replaced, anything else only with
    ``force``; never the input) and written through an exclusive temporary file renamed at the end; when
    writing fails (a full disk) nothing is left behind and the error says what had been salvaged."""
    from mcap.writer import Writer

    broken, out = Path(broken), Path(out)
    config = config or LogConfig()
    limits = limits or ReaderLimits()
    check_output(out, RECOVERED_LOG, force=force, others=[broken], option=option)
    try:
        src = open(broken, "rb")  # noqa: SIM115 - closed below
        size = os.fstat(src.fileno()).st_size
    except OSError as exc:
        raise LogError(broken, f"cannot read: {exc.strerror or exc}") from None
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = exclusive_temp(out)
        identity = inode_of(fd)
        dst = open(fd, "wb")  # noqa: SIM115 - closed below
    except OSError as exc:
        src.close()
        raise LogError(out, f"cannot create a file beside it: {exc.strerror or exc}") from None

    writer = Writer(
        dst,
        chunk_size=config.chunk_size_bytes,
        compression=config.mcap_compression(),
        enable_data_crcs=True,
    )
    writer.start(profile="", library=f"amosctl/{__version__} recover")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    tables = Tables(limits.max_table_bytes)
    messages = steps = metadata_records = 0
    budget = MetadataBudget(limits.max_table_bytes)
    last_ns: int | None = None
    start_ns = 0
    kept = 8
    complete = False
    damage: Malformed | None = None

    def take(item: Schema | Channel | Message, offset: int) -> None:
        nonlocal messages, steps, last_ns
        new = tables.check(item, offset)
        if isinstance(item, Schema):
            if new:
                schema_ids[item.id] = writer.register_schema(item.name, item.encoding, item.data)
        elif isinstance(item, Channel):
            if new:
                sid = schema_ids.get(item.schema_id, 0)
                channel_ids[item.id] = writer.register_channel(
                    item.topic, item.message_encoding, sid, item.metadata
                )
                topics[item.id] = item.topic
        else:
            writer.add_message(
                channel_ids[item.channel_id], item.log_time, item.data, item.publish_time, item.sequence
            )
            messages += 1
            steps += topics[item.channel_id] == TOPIC_CONTROLLER
            last_ns = item.log_time if last_ns is None else max(last_ns, item.log_time)

    try:
        try:
            for rec in outer_records(src, size, limits):
                if rec.opcode == Op.METADATA:
                    meta = budget.parse(rec)
                    writer.add_metadata(meta.name, meta.data)
                    metadata_records += 1
                    if meta.name == RUN_METADATA and meta.data.get(LOG_START_KEY, "").isdigit():
                        start_ns = int(meta.data[LOG_START_KEY])  # format 2: log times are wall clock
                elif rec.opcode == Op.FOOTER:
                    complete = True
                for item in record_items(rec, limits):
                    take(item, rec.offset)
                kept = rec.end
        except Malformed as exc:
            damage = exc
        if damage is not None and damage.offset == 0:
            raise LogError(broken, f"nothing to recover: {damage.reason}")
        dropped = 0 if complete else size - kept
        writer.add_metadata(
            RECOVER_METADATA,
            {
                "source": str(broken),
                "bytes_dropped": str(dropped),
                "damage": "" if damage is None else f"{damage.reason} (at byte {damage.offset})",
            },
        )
        writer.finish()
        dst.close()
        replace_atomically(tmp, out, expected_inode=identity)
    except OSError as exc:
        salvaged = f"{steps} steps ({messages} messages"
        salvaged += ")" if last_ns is None else f", up to {last_ns / 1e9:.3f} s)"
        raise LogError(
            out,
            f"cannot write: {exc.strerror or exc}; {salvaged} were salvaged from {broken} but could not "
            f"be written, so nothing was written ({broken} is unchanged: free space and run recover again)",
        ) from None
    finally:
        src.close()
        if not dst.closed:
            with contextlib.suppress(OSError):  # a full disk fails the flush of close() once more
                dst.close()
        tmp.unlink(missing_ok=True)
    return RecoveryReport(
        input=str(broken),
        output=str(out),
        input_complete=complete,
        messages=messages,
        steps=steps,
        metadata_records=metadata_records,
        last_good_t=None if last_ns is None else (last_ns - start_ns) / 1e9,
        bytes_total=size,
        bytes_kept=size if complete else kept,
        bytes_dropped=dropped,
        damage_offset=None if damage is None else damage.offset,
        damage=None if damage is None else damage.reason,
    )
