"""Hostile and damaged captures (issue 10): every read path refuses them with a CaptureError that
names the file, topic, frame and byte offset; nothing is inflated past the reader's limit; the
digest sees every byte; the CLI exits 1 with one line. Every crafted file is built here, from a
small valid capture."""

from __future__ import annotations

import functools
import hashlib
import json
import re
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import lz4.frame
import numpy as np
import pytest
import zstandard
from capture_support import metadata, random_poses, rectangle_image, ring_cameras
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Statistics,
)
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from mvvbench.capture import CaptureError, CaptureWriter, info, open_capture
from mvvbench.capture import format as fmt
from mvvbench.capture.chunks import (
    LIMITS_FILE,
    ReadLimits,
    chunk_records,
    configured_limits,
)
from mvvbench.capture.validation import validate_capture

FRAMES = 8
BOMB_ZEROS = 1 << 30  # the decompression bomb's message: 1 GiB of zeros
RLE_BLOCK = 1 << 17  # zstd's largest block, 128 KiB
FOOTER_SIZE = 29  # opcode, length, summary_start, summary_offset_start, summary_crc
FRAME_TOPICS = {*(fmt.image_topic(c) for c in range(3)), fmt.SKELETON_TOPIC, fmt.LABELS_TOPIC}


def write_plain_capture(path: Path, *, frames: int = FRAMES) -> Path:
    """A valid 3-camera capture in chunks of ~4 KiB, whose metadata names no studio performers
    (so that ``mvvbench features`` treats it as real footage)."""
    rig = ring_cameras(3)
    poses = random_poses(frames)
    with CaptureWriter(path, metadata=metadata(3, extra={}), cameras=rig, chunk_size=4096) as writer:
        for f in range(frames):
            images = [rectangle_image(c, f, cam.width, cam.height) for c, cam in enumerate(rig)]
            writer.write_frame(1_000 + f * 40_000_000, images, pose=poses[f], label=fmt.FrameLabel(f % 2, "p", "a", "s"))
    return path


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    return write_plain_capture(tmp_path_factory.mktemp("faults") / "good.mcap")


def chunk_indexes(path: Path) -> list[ChunkIndex]:
    with open_capture(path) as capture:
        return sorted(capture.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


def frame_chunk(path: Path) -> tuple[ChunkIndex, int]:
    """A chunk after the calibration's, and the first frame whose time it covers."""
    with open_capture(path) as capture:
        times = capture.timestamps_ns
    for index in chunk_indexes(path)[1:]:
        covered = np.flatnonzero((times >= index.message_start_time) & (times <= index.message_end_time))
        if len(covered):
            return index, int(covered[0])
    raise AssertionError("no chunk after the first covers a frame")


def data_start(index: ChunkIndex) -> int:
    """Offset of a chunk's compressed records: record header, 3 u64 + u32 crc, prefixed compression name, u64 length."""
    return index.chunk_start_offset + 9 + 28 + 4 + len(index.compression) + 8


def flipped(source: Path, target: Path, offset: int, bit: int = 0) -> Path:
    data = bytearray(source.read_bytes())
    data[offset] ^= 1 << bit
    target.write_bytes(bytes(data))
    return target


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def footer(data: bytes) -> tuple[int, int]:
    """(footer offset, summary_start)."""
    at = len(data) - 8 - FOOTER_SIZE
    return at, struct.unpack_from("<Q", data, at + 9)[0]


def data_end_offset(data: bytes) -> int:
    offset = 8
    while True:
        opcode, length = struct.unpack_from("<BQ", data, offset)
        if opcode == Opcode.DATA_END:
            return offset
        offset += 9 + length


def record_bytes(*records: object) -> bytes:
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return bytes(builder.end())


def zstd_rle_frame(prefix: bytes, zeros: int) -> bytes:
    """A zstd frame holding ``prefix`` then ``zeros`` zero bytes, 4 bytes per 128 KiB of zeros
    (raw block, then RLE blocks; no content size in the frame header), built without ever
    holding the zeros."""
    header = struct.pack("<I", 0xFD2FB528) + bytes([0x00, (17 - 10) << 3])  # no checksum, window 128 KiB

    def block(kind: int, size: int, last: bool) -> bytes:
        return (size << 3 | kind << 1 | last).to_bytes(3, "little")

    blocks = [block(0, len(prefix), False) + prefix]
    count = -(-zeros // RLE_BLOCK)
    for k in range(count):
        size = min(RLE_BLOCK, zeros - k * RLE_BLOCK)
        blocks.append(block(1, size, k == count - 1) + b"\x00")
    return header + b"".join(blocks)


@functools.lru_cache(maxsize=2)
def crc_of_zeros_after(prefix: bytes, zeros: int) -> int:
    crc, piece = zlib.crc32(prefix), bytes(1 << 20)
    for start in range(0, zeros, len(piece)):
        crc = zlib.crc32(piece[: min(len(piece), zeros - start)], crc)
    return crc


def with_extra_chunk(source: Path, target: Path, *, declared: int | None = None, zeros: int = BOMB_ZEROS) -> int:
    """Copy ``source`` with one more chunk, before the data end and indexed in a rebuilt summary
    (with its CRC): a Channel on the extra topic ``/extra/blob`` and one message of ``zeros``
    zero bytes at the first frame's time, zstd-compressed into RLE blocks (~32 KB for 1 GiB).
    ``declared`` overrides the uncompressed size the chunk header claims. Returns its offset."""
    data = source.read_bytes()
    with open(source, "rb") as stream:
        summary = make_reader(stream).get_summary()
    channel_id = max(summary.channels) + 1
    first_time = min(c.message_start_time for c in summary.chunk_indexes)
    channel = Channel(id=channel_id, topic="/extra/blob", message_encoding="application/octet-stream", schema_id=0, metadata={})
    channel_bytes = record_bytes(channel)
    message_head = record_bytes(Message(channel_id=channel_id, sequence=0, log_time=first_time, publish_time=first_time, data=b""))
    message_head = message_head[:1] + struct.pack("<Q", len(message_head) - 9 + zeros) + message_head[9:]
    prefix = channel_bytes + message_head
    size = len(prefix) + zeros
    compressed = zstd_rle_frame(prefix, zeros)
    chunk = Chunk(
        compression="zstd",
        data=compressed,
        message_start_time=first_time,
        message_end_time=first_time,
        uncompressed_crc=crc_of_zeros_after(prefix, zeros),
        uncompressed_size=size if declared is None else declared,
    )
    offset = data_end_offset(data)
    chunk_bytes = record_bytes(chunk)
    message_index = record_bytes(MessageIndex(channel_id=channel_id, records=[(first_time, len(channel_bytes))]))
    index = ChunkIndex(
        message_start_time=first_time,
        message_end_time=first_time,
        chunk_start_offset=offset,
        chunk_length=len(chunk_bytes),
        message_index_offsets={channel_id: offset + len(chunk_bytes)},
        message_index_length=len(message_index),
        compression="zstd",
        compressed_size=len(compressed),
        uncompressed_size=chunk.uncompressed_size,
    )
    stats = summary.statistics
    counts = {**stats.channel_message_counts, channel_id: 1}
    statistics = Statistics(
        message_count=stats.message_count + 1,
        schema_count=stats.schema_count,
        channel_count=stats.channel_count + 1,
        attachment_count=stats.attachment_count,
        metadata_count=stats.metadata_count,
        chunk_count=stats.chunk_count + 1,
        message_start_time=stats.message_start_time,
        message_end_time=stats.message_end_time,
        channel_message_counts=counts,
    )
    head = data[:offset] + chunk_bytes + message_index + record_bytes(DataEnd(0))
    section = record_bytes(
        *summary.schemas.values(),
        *summary.channels.values(),
        channel,
        statistics,
        *summary.chunk_indexes,
        index,
        *summary.attachment_indexes,
        *summary.metadata_indexes,
    )
    footer_bytes = record_bytes(Footer(summary_start=len(head), summary_offset_start=0, summary_crc=0))
    crc = zlib.crc32(section + footer_bytes[:-4])
    target.write_bytes(head + section + footer_bytes[:-4] + struct.pack("<I", crc) + b"\x89MCAP0\r\n")
    return offset


def features_fails(capture: Path, output: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """``mvvbench features CAPTURE output=OUTPUT`` (in this process) exits 1; returns its one error line."""
    from mvvbench.cli import main

    args = ["features", str(capture), f"output={output}", "track=false", "profile=smoke", "workers=1", f"cache_dir={tmp_path / 'cache'}"]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 1
    return one_error_line(capsys.readouterr().err, "mvvbench features: ")


def one_error_line(stderr: str, prefix: str) -> str:
    """The single line of ``stderr`` that starts with ``prefix`` (a progress bar may precede it)."""
    assert "Traceback" not in stderr, stderr
    found = re.findall(rf"{re.escape(prefix)}.*", stderr)
    assert len(found) == 1, stderr
    assert stderr.rstrip("\n").endswith(found[0]), stderr
    return found[0]


def info_fails(path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """``mvvbench info PATH`` exits 1; returns its one stderr line."""
    with pytest.raises(SystemExit) as exit_info:
        info.main([str(path)])
    assert exit_info.value.code == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ")
    return err.strip()


# ---- a flipped byte in a chunk's compressed data ---------------------------------------------


@pytest.fixture(scope="module")
def corrupt(good, tmp_path_factory) -> tuple[Path, ChunkIndex, int]:
    index, frame = frame_chunk(good)
    middle = data_start(index) + index.compressed_size // 2
    bad = flipped(good, tmp_path_factory.mktemp("corrupt") / "corrupt.mcap", middle, bit=4)
    return bad, index, frame


def test_corrupted_chunk_refuses_its_frame_naming_file_topic_frame_and_offset(corrupt):
    bad, index, frame = corrupt
    with open_capture(bad) as capture:
        with pytest.raises(CaptureError) as caught:
            capture.frame(frame)
        error = caught.value
        assert (error.path, error.frame, error.offset) == (bad, frame, index.chunk_start_offset)
        assert error.topic in FRAME_TOPICS
        assert re.search(r"fails its CRC|does not decompress|inflates to", error.message)
        assert str(error).startswith(f"{bad}: topic {error.topic}, frame {frame}, byte offset {index.chunk_start_offset}: ")
        with pytest.raises(CaptureError) as streamed:
            list(capture)
        assert streamed.value.offset == index.chunk_start_offset and streamed.value.frame is not None
        with pytest.raises(CaptureError):
            capture.encoded_images(frame)
        report = validate_capture(capture)
    assert not report.ok
    assert index.chunk_start_offset in [p.offset for p in report.problems]


def test_frames_in_other_chunks_still_read_exactly(good, corrupt):
    bad, index, _ = corrupt
    with open_capture(good) as reference, open_capture(bad) as capture:
        outside = [f for f, t in enumerate(capture.timestamps_ns) if not index.message_start_time <= t <= index.message_end_time]
        assert outside
        for f in outside:
            assert capture.encoded_images(f) == reference.encoded_images(f)


def test_info_reports_the_corrupted_chunk_in_one_line_and_exits_1(corrupt, capsys):
    bad, index, _ = corrupt
    line = info_fails(bad, capsys)
    assert line.startswith(f"error: invalid capture: {bad}: byte offset {index.chunk_start_offset}: ")


def test_features_exits_1_in_one_line_and_alters_nothing(corrupt, tmp_path, capsys, monkeypatch):
    bad, index, _ = corrupt
    monkeypatch.chdir(tmp_path)
    output = tmp_path / "features.npz"
    output.write_bytes(b"an earlier result")
    before = sha256(bad)
    line = features_fails(bad, output, tmp_path, capsys)
    assert str(bad) in line and f"byte offset {index.chunk_start_offset}" in line
    assert output.read_bytes() == b"an earlier result"
    assert sha256(bad) == before


# ---- the digest ------------------------------------------------------------------------------


def test_digest_is_the_sha256_of_every_byte(good, tmp_path):
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(good.read_bytes())
    with open_capture(good) as a, open_capture(copy) as b:
        assert a.digest == b.digest == sha256(good)


def test_digest_changes_with_a_flipped_byte_anywhere_in_chunk_data(good, tmp_path):
    with open_capture(good) as capture:
        reference = capture.digest
    for index in chunk_indexes(good)[1:]:  # the first holds the calibration: a flip there fails at open
        start = data_start(index)
        for offset in (start, start + index.compressed_size // 2, start + index.compressed_size - 1):
            bad = flipped(good, tmp_path / "flipped.mcap", offset)
            with open_capture(bad) as capture:
                assert capture.digest != reference, offset


# ---- decompression bombs ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def bombs(good, tmp_path_factory) -> dict[str, tuple[Path, int]]:
    """The bomb (a ~32 KB chunk declaring and holding a 1 GiB message), a chunk header claiming
    1 TiB, and a liar (declares 64 KiB, inflates to 1 GiB)."""
    folder = tmp_path_factory.mktemp("bombs")
    files = {}
    for name, declared in (("bomb", None), ("tebibyte", 1 << 40), ("liar", 1 << 16)):
        path = folder / f"{name}.mcap"
        files[name] = (path, with_extra_chunk(good, path, declared=declared))
    return files


def test_the_crafted_bomb_is_small_and_otherwise_valid(good, bombs):
    bomb, offset = bombs["bomb"]
    assert bomb.stat().st_size < good.stat().st_size + 40_000
    with open_capture(bomb, limits=ReadLimits(BOMB_ZEROS + 1024)) as capture:
        assert capture.topics["/extra/blob"] == ("", 1)
        index = next(c for c in capture.summary.chunk_indexes if c.chunk_start_offset == offset)
        assert index.uncompressed_size > BOMB_ZEROS and index.compressed_size < 40_000


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("bomb", "chunk declares {declared} bytes uncompressed, beyond the reader's limit of 268435456 bytes (256 MiB"),
        ("tebibyte", "chunk declares 1099511627776 bytes uncompressed, beyond the reader's limit of 268435456 bytes"),
        ("liar", "chunk inflates to more than the 65536 bytes it declares"),
    ],
)
def test_an_oversized_chunk_is_refused_before_it_is_inflated(bombs, name, expected):
    path, offset = bombs[name]
    with open_capture(path) as capture:
        assert capture.limits == configured_limits() == ReadLimits(256 << 20)
        index = next(c for c in capture.summary.chunk_indexes if c.chunk_start_offset == offset)
        expected = re.escape(expected.format(declared=index.uncompressed_size))
        with pytest.raises(CaptureError, match=expected) as caught:
            capture.chunk_records(index)
        assert caught.value.offset == offset
        assert len(capture.frame(0).encoded_images) == 3  # the frame topics are not in that chunk
        report = validate_capture(capture)
    assert not report.ok
    assert [p.offset for p in report.problems] == [offset]
    assert re.search(expected, report.problems[0].message)


INFO_WITH_PEAK = """
import contextlib, io, json, resource, sys
from mvvbench.cli import main
results = []
for path in sys.argv[1:]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            main(["info", path])
            code = 0
        except SystemExit as stop:
            code = stop.code
    results.append([code, err.getvalue()])
print(json.dumps([results, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss]))
"""
"""Runs ``mvvbench info`` on each path in one fresh process: ([exit code, stderr] per path, peak RSS KiB)."""


def info_with_peak(*paths: Path) -> tuple[list[tuple[int, str]], int]:
    result = subprocess.run(
        [sys.executable, "-c", INFO_WITH_PEAK, *map(str, paths)], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 0, result.stderr
    return tuple(json.loads(result.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
@pytest.mark.parametrize(
    ("declared", "expected"),
    [(1000, "chunk inflates to more than the 1000 bytes it declares"), (3 << 20, "chunk inflates to 1048576 bytes, not the 3145728")],
)
def test_a_chunk_that_misstates_its_size_is_refused_with_either_codec(compression, declared, expected):
    records = bytes(1 << 20)
    packed = zstandard.compress(records) if compression == "zstd" else lz4.frame.compress(records)
    chunk = Chunk(
        compression=compression, data=packed, message_start_time=0, message_end_time=0, uncompressed_crc=0, uncompressed_size=declared
    )
    with pytest.raises(CaptureError, match=re.escape(expected)):
        chunk_records(chunk, limits=ReadLimits(256 << 20), path=Path("x.mcap"), offset=8)


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_garbage_compressed_data_is_a_capture_error_with_either_codec(compression):
    chunk = Chunk(
        compression=compression,
        data=b"not compressed at all",
        message_start_time=0,
        message_end_time=0,
        uncompressed_crc=0,
        uncompressed_size=100,
    )
    with pytest.raises(CaptureError, match=rf"x.mcap: byte offset 8: chunk (does not decompress \({compression}\)|inflates to)"):
        chunk_records(chunk, limits=ReadLimits(256 << 20), path=Path("x.mcap"), offset=8)


def test_info_on_decompression_bombs_exits_1_and_peaks_far_below_the_bomb(good, bombs):
    (good_result,), good_peak = info_with_peak(good)
    assert good_result == [0, ""]
    results, bomb_peak = info_with_peak(*(path for path, _ in bombs.values()))
    for (path, offset), (code, err) in zip(bombs.values(), results, strict=True):
        assert code == 1
        assert len(err.strip().splitlines()) == 1 and err.startswith(f"error: invalid capture: {path}: byte offset {offset}: "), err
    print(f"peak RSS of mvvbench info: good file {good_peak / 1024:.0f} MiB, the three bombs {bomb_peak / 1024:.0f} MiB")
    assert bomb_peak < good_peak + 128 * 1024  # inflating the bomb would add 1024 MiB


def test_recovery_skips_a_bomb_chunk_without_inflating_it(bombs, tmp_path):
    bomb, _ = bombs["bomb"]
    data = bomb.read_bytes()
    _, summary_start = footer(data)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: summary_start - 1])
    with pytest.warns(UserWarning, match=r"1 damaged chunks skipped"):
        capture = open_capture(cut, recover=True)
    with capture:
        assert capture.frame_count == FRAMES


def test_the_limit_is_read_from_conf(good, tmp_path, monkeypatch):
    for name, mib in (("small", "0.001"), ("negative", "-3")):
        (tmp_path / name).mkdir()
        (tmp_path / name / LIMITS_FILE).write_text(f"max_uncompressed_mib: {mib}\n")
    monkeypatch.setenv("MVVBENCH_CONF", str(tmp_path / "small"))
    assert configured_limits() == ReadLimits(1048)
    with pytest.raises(CaptureError, match=r"beyond the reader's limit of 1048 bytes \(0.000999451 MiB: max_uncompressed_mib"):
        open_capture(good)
    monkeypatch.setenv("MVVBENCH_CONF", str(tmp_path / "negative"))
    with pytest.raises(ValueError, match="max_uncompressed_mib must be a positive number of MiB, got -3"):
        open_capture(good)


# ---- a flipped bit in a chunk's length field -------------------------------------------------


@pytest.mark.parametrize("bit", [3, 20, 45])
def test_flipped_chunk_length_is_refused_by_both_readers(good, tmp_path, capsys, bit):
    index, frame = frame_chunk(good)
    bad = flipped(good, tmp_path / "length.mcap", index.chunk_start_offset + 1 + bit // 8, bit % 8)
    with open_capture(bad) as capture:
        with pytest.raises(CaptureError) as caught:
            capture.frame(frame)
        assert (caught.value.frame, caught.value.offset) == (frame, index.chunk_start_offset)
        assert caught.value.topic in FRAME_TOPICS
        report = validate_capture(capture)
    streaming = [p for p in report.problems if p.message.startswith("the streaming reader refuses the file")]
    assert len(streaming) == 1 and streaming[0].offset == index.chunk_start_offset
    assert info_fails(bad, capsys).startswith(f"error: invalid capture: {bad}: byte offset {index.chunk_start_offset}: ")


def test_the_streaming_reader_accepts_a_good_file(good):
    with open_capture(good) as capture:
        streamed = [c.offset for c in capture.stream_chunks()]
        assert streamed == [c.chunk_start_offset for c in chunk_indexes(good)]
        assert validate_capture(capture).ok


def test_data_section_crc_is_checked_by_the_streaming_walk_as_mcap_computes_it(good, tmp_path):
    data = bytearray(good.read_bytes())
    end = data_end_offset(bytes(data))
    data[end + 9 : end + 13] = struct.pack("<I", zlib.crc32(data[:end]))  # mcap's writer leaves it 0
    with_crc = tmp_path / "crc.mcap"
    with_crc.write_bytes(bytes(data))
    with open(with_crc, "rb") as stream:
        assert sum(1 for _ in StreamReader(stream, validate_crcs=True).records)  # mcap's own convention agrees
    with open_capture(with_crc) as capture:
        assert validate_capture(capture).ok
    with open_capture(good) as capture:
        record = capture.summary.metadata_indexes[0]
    bad = flipped(with_crc, tmp_path / "metadata.mcap", record.offset + record.length - 2)  # a metadata value
    with open_capture(bad) as capture:
        problems = validate_capture(capture).problems
    assert [p.message.split(" (")[0] for p in problems] == ["the streaming reader refuses the file: the data section fails its CRC"]
    assert problems[0].offset == end


def test_a_flipped_byte_in_the_frame_time_attachment_is_refused_at_open(good, tmp_path):
    with open_capture(good) as capture:
        index = capture.summary.attachment_indexes[0]
    assert index.name == fmt.TIMESTAMPS_ATTACHMENT
    bad = flipped(good, tmp_path / "times.mcap", index.offset + index.length - 4 - 3)  # inside the last frame time
    with pytest.raises(CaptureError, match=r"attachment 'mvvbench.timestamps_ns' fails its CRC") as caught:
        open_capture(bad)
    assert caught.value.offset == index.offset


# ---- a flipped bit in the summary section ----------------------------------------------------


def test_every_flip_in_the_summary_section_is_a_capture_error(good, tmp_path):
    data = good.read_bytes()
    footer_at, summary_start = footer(data)
    bad = tmp_path / "summary.mcap"
    for offset in range(summary_start, footer_at + 9 + 20, 37):
        flipped(good, bad, offset, bit=offset % 8)
        with pytest.raises(CaptureError) as caught:
            open_capture(bad)
        assert caught.value.path == bad, offset


def test_a_summary_without_a_crc_that_does_not_parse_is_a_capture_error(good, tmp_path):
    data = bytearray(good.read_bytes())
    footer_at, summary_start = footer(data)
    data[footer_at + 9 + 16 : footer_at + 9 + 20] = bytes(4)  # a writer that leaves the summary CRC out
    topic = data.index(b"/cam1/image", summary_start)
    data[topic + 1] = 0xFF  # not UTF-8
    bad = tmp_path / "nocrc.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(CaptureError, match=r"the summary section does not parse: UnicodeDecodeError") as caught:
        open_capture(bad)
    assert caught.value.offset == summary_start


def test_info_on_a_flipped_summary_exits_1_in_one_line(good, tmp_path, capsys):
    _, summary_start = footer(good.read_bytes())
    bad = flipped(good, tmp_path / "summary.mcap", summary_start + 100)
    line = info_fails(bad, capsys)
    assert line.startswith(f"error: {bad}: byte offset {summary_start}: the summary section fails its CRC")
    with pytest.warns(UserWarning, match=r"fails its CRC .*Recovering"), open_capture(bad, recover=True) as capture:
        assert capture.frame_count == FRAMES


# ---- a capture with no frames ----------------------------------------------------------------


def write_frameless(source: Path, target: Path, *, attachment: bool) -> Path:
    """``source`` with only its calibration and transforms: no image, pose or label, and an empty
    frame-time attachment (or none)."""
    with open(source, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        records = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        kept = [(c, m) for _, c, m in reader.iter_messages() if c.topic == fmt.TF_TOPIC or c.topic.endswith("/calibration")]
    with open(target, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start()
        for name, record in records:
            writer.add_metadata(name, record)
        schemas = {s.id: writer.register_schema(s.name, s.encoding, s.data) for s in summary.schemas.values()}
        channels = {c.id: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id]) for c in summary.channels.values()}
        for channel, message in kept:
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        if attachment:
            writer.add_attachment(0, 0, fmt.TIMESTAMPS_ATTACHMENT, fmt.TIMESTAMPS_MEDIA_TYPE, b"")
        writer.finish()
    return target


@pytest.mark.parametrize(
    ("attachment", "expected"),
    [(True, "holds no frame times: the capture has no frames"), (False, "the capture holds no frames")],
)
def test_a_capture_with_no_frames_is_invalid(good, tmp_path, capsys, attachment, expected):
    empty = write_frameless(good, tmp_path / "empty.mcap", attachment=attachment)
    with pytest.raises(CaptureError, match=expected):
        open_capture(empty)
    assert expected in info_fails(empty, capsys)


def test_features_on_a_capture_with_no_frames_exits_1_in_one_line(good, tmp_path, capsys, monkeypatch):
    empty = write_frameless(good, tmp_path / "empty.mcap", attachment=False)
    monkeypatch.chdir(tmp_path)
    output = tmp_path / "features.npz"
    assert "the capture holds no frames" in features_fails(empty, output, tmp_path, capsys)
    assert not output.exists()
