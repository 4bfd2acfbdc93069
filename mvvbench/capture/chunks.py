"""Read MCAP records from an untrusted file without trusting its lengths.

Every length a file declares is checked before anything of that size is allocated: a record
must fit in the file and in ``ReadLimits.max_uncompressed_bytes``; a chunk whose declared
uncompressed size is beyond the limit is refused before it is inflated, and inflation stops one
byte past the declared size, so a chunk that lies about its size cannot inflate further. Each
chunk's CRC-32 of its uncompressed records is verified. ``stream_chunks`` walks the file record
by record, as a streaming reader does, so that a damaged length field is found even where the
chunk index would skip over it. Every refusal is a ``CaptureError`` naming the byte offset.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import BinaryIO

import lz4.frame
import yaml
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk

from mvvbench.base.paths import conf_dir
from mvvbench.capture.errors import CaptureError

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEADER = struct.Struct("<BQ")  # opcode u8, body length u64
RECORD_ERRORS = (McapError, struct.error, ValueError)
"""What a malformed record body makes the mcap record parsers raise (ValueError covers bad UTF-8)."""
LIMITS_FILE = "capture.yaml"
_CHUNK_HEAD = struct.Struct("<QQQII")  # message_start_time, message_end_time, uncompressed_size, crc, compression name length
_MIB = 1 << 20


@dataclass(frozen=True)
class ReadLimits:
    """What a reader will hold in memory: ``max_uncompressed_bytes`` bounds a chunk after
    decompression and any single record, bytes."""

    max_uncompressed_bytes: int

    def __post_init__(self) -> None:
        if self.max_uncompressed_bytes < 1:
            raise ValueError(f"max_uncompressed_bytes must be at least 1, got {self.max_uncompressed_bytes}")


@lru_cache(maxsize=4)
def _load_limits(path: Path) -> ReadLimits:
    try:
        values = yaml.safe_load(path.read_text()) or {}
        mib = values["max_uncompressed_mib"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
        raise ValueError(f"{path}: cannot read the capture reader's limits ({error!r})") from None
    if isinstance(mib, bool) or not isinstance(mib, (int, float)) or not mib > 0:
        raise ValueError(f"{path}: max_uncompressed_mib must be a positive number of MiB, got {mib!r}")
    return ReadLimits(int(mib * _MIB))


def configured_limits() -> ReadLimits:
    """The limits in ``capture.yaml`` of the configuration folder (``mvvbench.base.paths.conf_dir``)."""
    return _load_limits(conf_dir() / LIMITS_FILE)


def read_record(file: BinaryIO, offset: int, *, size: int, limits: ReadLimits, path: Path, opcode: int | None = None) -> tuple[int, bytes]:
    """(opcode, body) of the record at ``offset``; its length is checked against the file and the limit first."""
    if offset < len(MAGIC) or offset + RECORD_HEADER.size > size:
        raise CaptureError(f"a record header at this offset lies outside the file ({size} bytes)", path=path, offset=offset)
    file.seek(offset)
    found, length = RECORD_HEADER.unpack(file.read(RECORD_HEADER.size))
    if opcode is not None and found != opcode:
        raise CaptureError(f"expected a {Opcode(opcode).name} record here, found {_opcode_name(found)}", path=path, offset=offset)
    if offset + RECORD_HEADER.size + length > size:
        raise CaptureError(
            f"the {_opcode_name(found)} record here declares {length} bytes but only"
            f" {size - offset - RECORD_HEADER.size} remain in the file ({size} bytes)",
            path=path,
            offset=offset,
        )
    if length > limits.max_uncompressed_bytes:
        raise CaptureError(
            f"the {_opcode_name(found)} record here declares {length} bytes, {beyond_limit(limits)}", path=path, offset=offset
        )
    return found, file.read(length)


def parse_record(opcode: int, body: bytes, *, path: Path, offset: int) -> McapRecord:
    """The ``mcap.records`` record of a Schema, Channel, Message, Metadata or Attachment body
    (an attachment's CRC is verified)."""
    stream = ReadDataStream(io.BytesIO(body))
    try:
        if opcode == Opcode.ATTACHMENT:
            record = Attachment.read(stream)
            (stored,) = struct.unpack("<I", body[-4:])
            if stored and stored != zlib.crc32(body[:-4]):
                raise CaptureError(f"attachment {record.name!r} fails its CRC: its data is corrupted", path=path, offset=offset)
            return record
        readers: dict[int, Callable[[], McapRecord]] = {
            Opcode.SCHEMA: lambda: Schema.read(stream),
            Opcode.CHANNEL: lambda: Channel.read(stream),
            Opcode.MESSAGE: lambda: Message.read(stream, len(body)),
            Opcode.METADATA: lambda: Metadata.read(stream),
        }
        return readers[opcode]()
    except RECORD_ERRORS as error:
        raise CaptureError(f"the {_opcode_name(opcode)} record here does not parse: {error!r}", path=path, offset=offset) from None


def parse_chunk(body: bytes, *, path: Path, offset: int | None) -> Chunk:
    """The Chunk record of ``body``, its compressed records not yet inflated; its inner lengths are checked first."""
    head = _CHUNK_HEAD.size
    if len(body) < head:
        raise CaptureError(f"chunk record of {len(body)} bytes is shorter than a chunk header", path=path, offset=offset)
    name_length = _CHUNK_HEAD.unpack_from(body)[-1]
    if head + name_length + 8 > len(body):
        raise CaptureError(f"chunk header declares a {name_length}-byte compression name, beyond the record", path=path, offset=offset)
    try:
        body[head : head + name_length].decode()
    except UnicodeDecodeError:
        raise CaptureError(f"chunk compression name {body[head : head + name_length]!r} is not UTF-8", path=path, offset=offset) from None
    (records_length,) = struct.unpack_from("<Q", body, head + name_length)
    data_start = head + name_length + 8
    if records_length != len(body) - data_start:
        raise CaptureError(
            f"chunk header declares {records_length} bytes of records, the record holds {len(body) - data_start}",
            path=path,
            offset=offset,
        )
    return Chunk.read(ReadDataStream(io.BytesIO(body)))  # the library's parser, now that every length is known good


def chunk_records(chunk: Chunk, *, limits: ReadLimits, path: Path, offset: int | None) -> list[McapRecord]:
    """The records of ``chunk``: refused before inflation if it declares more than the limit,
    inflated no further than its declared size, and its CRC verified."""
    declared = chunk.uncompressed_size
    if declared > limits.max_uncompressed_bytes:
        raise CaptureError(
            f"chunk declares {declared} bytes uncompressed, {beyond_limit(limits)}; refused before inflating", path=path, offset=offset
        )
    data = inflate(chunk.compression, chunk.data, declared, path=path, offset=offset)
    if len(data) != declared:
        more = "more than" if len(data) > declared else f"{len(data)} bytes, not"
        raise CaptureError(f"chunk inflates to {more} the {declared} bytes it declares", path=path, offset=offset)
    if chunk.uncompressed_crc:
        computed = zlib.crc32(data)
        if computed != chunk.uncompressed_crc:
            raise CaptureError(
                f"chunk fails its CRC (stored 0x{chunk.uncompressed_crc:08x}, computed 0x{computed:08x}): its data is corrupted",
                path=path,
                offset=offset,
            )
    plain = Chunk(
        compression="",
        data=data,
        message_start_time=chunk.message_start_time,
        message_end_time=chunk.message_end_time,
        uncompressed_crc=0,
        uncompressed_size=declared,
    )
    try:
        return breakup_chunk(plain)
    except RECORD_ERRORS as error:
        raise CaptureError(f"the records inside the chunk do not parse: {error!r}", path=path, offset=offset) from None


def inflate(compression: str, data: bytes, declared: int, *, path: Path, offset: int | None) -> bytes:
    """``data`` decompressed, at most ``declared + 1`` bytes of it (one more shows a chunk that lies)."""
    try:
        if compression == "":
            return data
        if compression == "zstd":
            reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True)
            return _bounded(reader.read, declared + 1)
        if compression == "lz4":
            return _bounded(_lz4_reader(data), declared + 1)
    except (zstandard.ZstdError, RuntimeError) as error:
        raise CaptureError(f"chunk does not decompress ({compression}): {error}", path=path, offset=offset) from None
    raise CaptureError(f"chunk compression {compression!r} is not zstd, lz4 or none", path=path, offset=offset)


def _bounded(read: Callable[[int], bytes], most: int) -> bytes:
    pieces, total = [], 0
    while total < most and (piece := read(most - total)):
        pieces.append(piece)
        total += len(piece)
    return pieces[0] if len(pieces) == 1 else b"".join(pieces)


def _lz4_reader(data: bytes) -> Callable[[int], bytes]:
    decompressor = lz4.frame.LZ4FrameDecompressor()
    pending = [data]

    def read(most: int) -> bytes:
        if decompressor.eof or (decompressor.needs_input and not pending):
            return b""
        return decompressor.decompress(pending.pop() if pending else b"", max_length=most)

    return read


def index_disagreements(index: ChunkIndex, chunk: Chunk, length: int) -> list[str]:
    """How a chunk record (``length`` bytes with its header) differs from its chunk index entry; [] if it agrees."""
    pairs = {
        "record length": (index.chunk_length, length),
        "compression": (index.compression, chunk.compression),
        "compressed size": (index.compressed_size, len(chunk.data)),
        "uncompressed size": (index.uncompressed_size, chunk.uncompressed_size),
        "message start time": (index.message_start_time, chunk.message_start_time),
        "message end time": (index.message_end_time, chunk.message_end_time),
    }
    return [f"{name}: index {a!r}, record {b!r}" for name, (a, b) in pairs.items() if a != b]


@dataclass
class StreamedChunk:
    """A chunk as the streaming walk found it: ``length`` includes the 9-byte record header;
    ``records`` is None when the chunk is damaged, and ``problem`` says how."""

    offset: int
    length: int
    chunk: Chunk
    records: list[McapRecord] | None
    problem: CaptureError | None


def stream_chunks(file: BinaryIO, size: int, *, limits: ReadLimits, path: Path) -> Iterator[StreamedChunk]:
    """Every chunk in file order, reading the file as a streaming reader does: record by record
    from the leading magic to the footer and closing magic. A chunk that does not inflate or fails
    its CRC is yielded with its problem; a record whose length or body is malformed, a data
    section CRC mismatch, or a missing footer ends the walk with a CaptureError at its offset."""
    file.seek(0)
    if file.read(len(MAGIC)) != MAGIC:
        raise CaptureError("not an MCAP file (bad magic at the start)", path=path, offset=0)
    data_crc = zlib.crc32(MAGIC)
    offset = len(MAGIC)
    while True:
        opcode, body = read_record(file, offset, size=size, limits=limits, path=path)
        length = RECORD_HEADER.size + len(body)
        if opcode == Opcode.DATA_END:
            (stored,) = struct.unpack("<I", body[:4]) if len(body) >= 4 else (0,)
            if stored and stored != data_crc:
                raise CaptureError(
                    f"the data section fails its CRC (stored 0x{stored:08x}, computed 0x{data_crc:08x})", path=path, offset=offset
                )
        elif opcode == Opcode.FOOTER:
            file.seek(offset + length)
            if offset + length + len(MAGIC) != size or file.read(len(MAGIC)) != MAGIC:
                raise CaptureError("the footer is not followed by the closing magic at the end of the file", path=path, offset=offset)
            return
        elif opcode == Opcode.CHUNK:
            chunk = parse_chunk(body, path=path, offset=offset)
            try:
                yield StreamedChunk(offset, length, chunk, chunk_records(chunk, limits=limits, path=path, offset=offset), None)
            except CaptureError as problem:
                yield StreamedChunk(offset, length, chunk, None, problem)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA, Opcode.ATTACHMENT):
            parse_record(opcode, body, path=path, offset=offset)
        data_crc = zlib.crc32(body, zlib.crc32(RECORD_HEADER.pack(opcode, len(body)), data_crc))
        offset += length


def beyond_limit(limits: ReadLimits) -> str:
    """The words that say a size is over ``limits``, and where to change it."""
    return (
        f"beyond the reader's limit of {limits.max_uncompressed_bytes} bytes"
        f" ({limits.max_uncompressed_bytes / _MIB:g} MiB: max_uncompressed_mib in conf/{LIMITS_FILE})"
    )


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"
