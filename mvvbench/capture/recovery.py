"""Diagnose and recover an MCAP file whose summary is missing or cut off.

An MCAP file is a sequence of records, each ``opcode u8, length u64, body``. Walking those
headers (seeking over the bodies) finds where a file stops being intact: a record whose length
runs past the end of the file is where it was truncated; a file that ends cleanly after a data
record, without a footer, is one whose writer never finished. Recovery rebuilds a ``Summary``
(chunk index, channels, schemas, metadata index, statistics) from the intact records so that
the capture reader can read them, through the same bounded chunk reader as a whole file.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.summary import Summary

from mvvbench.capture import chunks
from mvvbench.capture.chunks import ReadLimits
from mvvbench.capture.errors import CaptureError

_MAGIC_SIZE = 8
_RECORD_HEADER = struct.Struct("<BQ")


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"


def _walk(file: BinaryIO, size: int) -> Iterator[tuple[int, int, int]]:
    """(offset, opcode, body length) of each complete record after the leading magic; stops at a
    record that runs past the end of the file (the caller sees the offset it stopped at) or after
    the footer."""
    pos = _MAGIC_SIZE
    while pos + _RECORD_HEADER.size <= size:
        file.seek(pos)
        opcode, length = _RECORD_HEADER.unpack(file.read(_RECORD_HEADER.size))
        if pos + _RECORD_HEADER.size + length > size:
            return
        yield pos, opcode, length
        if opcode == Opcode.FOOTER:
            return
        pos += _RECORD_HEADER.size + length


def diagnose_missing_summary(file: BinaryIO, path: Path, size: int) -> CaptureError:
    """The CaptureError that says why this file has no usable summary, with the byte offset."""
    end = _MAGIC_SIZE
    last_data = None
    section = "data section"
    for offset, opcode, length in _walk(file, size):
        end = offset + _RECORD_HEADER.size + length
        if opcode == Opcode.FOOTER:
            if end + _MAGIC_SIZE > size:
                return CaptureError("truncated: the closing magic after the footer is cut off", path=path, offset=end)
            return CaptureError("not indexed: the file has no summary section or no chunk index", path=path, offset=offset)
        if opcode == Opcode.DATA_END:
            section = "summary section"
        else:
            last_data = _opcode_name(opcode)
    if end == size:
        return CaptureError(
            f"the writer never finished: the file ends cleanly after a {last_data} record, with no summary or footer",
            path=path,
            offset=end,
        )
    file.seek(end)
    head = file.read(_RECORD_HEADER.size)
    if len(head) < _RECORD_HEADER.size:
        return CaptureError(f"truncated in the {section}: a record header is cut off ({len(head)} of 9 bytes)", path=path, offset=end)
    opcode, length = _RECORD_HEADER.unpack(head)
    available = size - end - _RECORD_HEADER.size
    return CaptureError(
        f"truncated in the {section}: the {_opcode_name(opcode)} record here declares {length} bytes but only {available}"
        f" remain in the file ({size} bytes)",
        path=path,
        offset=end,
    )


def recover_summary(file: BinaryIO, size: int, *, limits: ReadLimits, path: Path) -> tuple[Summary, int, int]:
    """Rebuild a Summary from the intact records.

    Returns the summary, the number of intact bytes and the number of chunks lost: a chunk
    that is malformed, beyond ``limits``, does not decompress or fails its CRC is skipped, as is
    any other record that does not parse; everything before the first record that runs past
    the end of the file is kept.
    """
    lost_chunks = 0
    summary = Summary()
    counts: Counter[int] = Counter()
    times: list[int] = []
    intact = _MAGIC_SIZE
    for offset, opcode, length in _walk(file, size):
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            break
        intact = offset + _RECORD_HEADER.size + length
        if opcode not in (Opcode.CHUNK, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.ATTACHMENT):
            continue
        try:
            _, body = chunks.read_record(file, offset, size=size, limits=limits, path=path)
            if opcode == Opcode.CHUNK:
                chunk = chunks.parse_chunk(body, path=path, offset=offset)
                records = chunks.chunk_records(chunk, limits=limits, path=path, offset=offset)
            else:
                record = chunks.parse_record(opcode, body, path=path, offset=offset)
        except CaptureError:
            lost_chunks += opcode == Opcode.CHUNK
            continue
        if opcode == Opcode.CHUNK:
            for record in records:
                if isinstance(record, Message):
                    counts[record.channel_id] += 1
                    times.append(record.log_time)
                else:
                    _add_definition(summary, record)
            summary.chunk_indexes.append(
                ChunkIndex(
                    message_start_time=chunk.message_start_time,
                    message_end_time=chunk.message_end_time,
                    chunk_start_offset=offset,
                    chunk_length=_RECORD_HEADER.size + length,
                    message_index_offsets={},
                    message_index_length=0,
                    compression=chunk.compression,
                    compressed_size=len(chunk.data),
                    uncompressed_size=chunk.uncompressed_size,
                )
            )
        elif isinstance(record, (Schema, Channel)):
            _add_definition(summary, record)
        elif isinstance(record, Metadata):
            summary.metadata_indexes.append(MetadataIndex(offset=offset, length=intact - offset, name=record.name))
        elif isinstance(record, Attachment):
            summary.attachment_indexes.append(
                AttachmentIndex(
                    offset=offset,
                    length=intact - offset,
                    log_time=record.log_time,
                    create_time=record.create_time,
                    data_size=len(record.data),
                    name=record.name,
                    media_type=record.media_type,
                )
            )
    summary.statistics = Statistics(
        message_count=sum(counts.values()),
        schema_count=len(summary.schemas),
        channel_count=len(summary.channels),
        attachment_count=len(summary.attachment_indexes),
        metadata_count=len(summary.metadata_indexes),
        chunk_count=len(summary.chunk_indexes),
        message_start_time=min(times, default=0),
        message_end_time=max(times, default=0),
        channel_message_counts=dict(counts),
    )
    return summary, intact, lost_chunks


def _add_definition(summary: Summary, record: object) -> None:
    if isinstance(record, Schema):
        summary.schemas[record.id] = record
    elif isinstance(record, Channel):
        summary.channels[record.id] = record
