"""Open a capture: cameras, frame times, random access through the MCAP index, streaming.

``open_capture(path)`` reads only the summary section (its CRC verified), the metadata records,
the frame-time attachment and the chunk that holds the calibration. ``frame(i)`` reads the
messages logged at ``timestamps_ns[i]``: only the chunks whose time range, in the chunk index,
covers that time. Every chunk is read through ``mvvbench.capture.chunks``: its record must agree
with its index entry, it is inflated no further than its declared size (and not at all beyond
``ReadLimits``), and its CRC is verified, so a corrupted frame is refused with a ``CaptureError``
rather than read wrong. A file without a usable summary (truncated, or its writer never
finished) is refused; with ``recover=True`` its intact records are walked once to rebuild an
index of the intact chunks, and what survived is readable, with a warning.
"""

from __future__ import annotations

import hashlib
import heapq
import io
import struct
import warnings
import zlib
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np
from google.protobuf.message import DecodeError
from mcap.opcode import Opcode
from mcap.records import (
    AttachmentIndex,
    Channel,
    ChunkIndex,
    Footer,
    McapRecord,
    Message,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

from mvvbench.capture import chunks, messages
from mvvbench.capture import format as fmt
from mvvbench.capture.camera import Camera
from mvvbench.capture.chunks import MAGIC as MCAP_MAGIC
from mvvbench.capture.chunks import RECORD_ERRORS, ReadLimits
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.images import decode_image
from mvvbench.capture.recovery import diagnose_missing_summary, recover_summary
from mvvbench.capture.schemas import MESSAGE_CLASSES
from mvvbench.skeleton.joints import Skeleton

_FOOTER = struct.Struct("<BQQQI")  # opcode, length (20), summary_start, summary_offset_start, summary_crc


@dataclass
class Frame:
    """One multi-view frame.

    Attributes:
        index: frame number i, from 0.
        timestamp_ns: nanoseconds since the capture start (the messages' ``log_time``).
        encoded_images: one JPEG/PNG byte string per camera, in camera order.
        pose: the ground truth, or None.
        label: the annotation, or None.
    """

    index: int
    timestamp_ns: int
    encoded_images: list[bytes]
    pose: fmt.FramePose | None
    label: fmt.FrameLabel | None
    _path: Path = field(repr=False)
    _sizes: list[tuple[int, int]] = field(repr=False)

    @cached_property
    def images(self) -> list[np.ndarray]:
        """One BGR uint8 (H, W, 3) image per camera, decoded (headers checked first)."""
        return self.decode_images()

    def decode_images(self, reduction: int = 1) -> list[np.ndarray]:
        """Images decoded at 1/``reduction`` of full size (1, 2, 4 or 8): BGR uint8 (H/r, W/r, 3)."""
        return [
            decode_image(
                data,
                path=self._path,
                topic=fmt.image_topic(c),
                frame=self.index,
                expected_size=size,
                reduction=reduction,
            )
            for c, (data, size) in enumerate(zip(self.encoded_images, self._sizes, strict=True))
        ]


class PoseArrays(NamedTuple):
    """All ground truth of a capture: local_rotations (F, 21, 4) wxyz, positions (F, 21, 3) world m,
    root_positions (F, 3) world m, bone_offsets (F, 21, 3) m (parent frame)."""

    local_rotations: np.ndarray
    positions: np.ndarray
    root_positions: np.ndarray
    bone_offsets: np.ndarray


class Capture:
    """An open capture file; use ``open_capture``. Close it (or use it as a context manager)."""

    def __init__(self, path: str | Path, *, recover: bool = False, limits: ReadLimits | None = None) -> None:
        self.path = Path(path)
        self.limits = limits or chunks.configured_limits()
        self.recovered = False
        self.timestamps_ns: np.ndarray = np.zeros(0, dtype=np.int64)
        self._frame_of_time: dict[int, int] = {}
        try:
            self._file = open(self.path, "rb")
        except OSError as error:
            raise CaptureError(f"cannot open: {error.strerror}", path=self.path) from None
        try:
            self._open(recover)
        except BaseException:
            self._file.close()
            raise

    def _open(self, recover: bool) -> None:
        self.size = self.path.stat().st_size
        if self._file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise CaptureError("not an MCAP file (bad magic at the start)", path=self.path, offset=0)
        try:
            summary = self._read_summary()
            problem = None if summary is not None else diagnose_missing_summary(self._file, self.path, self.size)
        except CaptureError as damaged:
            summary, problem = None, damaged
        if summary is None:
            if not recover:
                raise problem
            summary, recovered_bytes, lost_chunks = recover_summary(self._file, self.size, limits=self.limits, path=self.path)
            lost = f"; {lost_chunks} damaged chunks skipped" if lost_chunks else ""
            warnings.warn(
                f"{problem}. Recovering: reading the {len(summary.chunk_indexes)} intact chunks"
                f" ({recovered_bytes} of {self.size} bytes{lost}); frames after the damage are lost",
                stacklevel=3,
            )
            self.recovered = True
        self.summary: Summary = summary
        self.topics: dict[str, tuple[str, int]] = self._check_channels()
        self.metadata = self._read_metadata()
        self.skeleton = self._read_skeleton()
        self.cameras = self._read_cameras()
        self.timestamps_ns = self._read_timestamps()
        if len(self.timestamps_ns) == 0:
            raise CaptureError("the capture holds no frames (no time at which every camera has an image)", path=self.path)
        self._frame_of_time = {int(t): i for i, t in enumerate(self.timestamps_ns)}

    # ---- opening -------------------------------------------------------------------------

    def _read_summary(self) -> Summary | None:
        """The summary section, or None where the file has none (no footer, or no chunk index);
        CaptureError where it is there but fails its CRC or does not parse."""
        footer_at = self.size - len(MCAP_MAGIC) - _FOOTER.size
        if footer_at < len(MCAP_MAGIC):
            return None
        self._file.seek(footer_at)
        tail = self._file.read(_FOOTER.size + len(MCAP_MAGIC))
        opcode, length, summary_start, _, summary_crc = _FOOTER.unpack(tail[: _FOOTER.size])
        if tail[_FOOTER.size :] != MCAP_MAGIC or opcode != Opcode.FOOTER or length != _FOOTER.size - 9:
            return None
        if summary_start == 0:
            return None
        if not len(MCAP_MAGIC) <= summary_start <= footer_at:
            raise CaptureError(
                f"the footer points at a summary section at byte {summary_start}, outside the file", path=self.path, offset=footer_at
            )
        if footer_at - summary_start > self.limits.max_uncompressed_bytes:
            raise CaptureError(
                f"the summary section is {footer_at - summary_start} bytes, {chunks.beyond_limit(self.limits)}",
                path=self.path,
                offset=summary_start,
            )
        self._file.seek(summary_start)
        section = self._file.read(self.size - summary_start)
        computed = zlib.crc32(section[: footer_at - summary_start + _FOOTER.size - 4])
        if summary_crc and computed != summary_crc:
            raise CaptureError(
                f"the summary section fails its CRC (stored 0x{summary_crc:08x}, computed 0x{computed:08x}): it is corrupted",
                path=self.path,
                offset=summary_start,
            )
        try:
            summary = _parse_summary(section)
        except RECORD_ERRORS as error:
            raise CaptureError(f"the summary section does not parse: {error!r}", path=self.path, offset=summary_start) from None
        return summary if summary.chunk_indexes else None

    def _check_channels(self) -> dict[str, tuple[str, int]]:
        """Topic -> (schema name, message count); refuses a format topic with the wrong schema."""
        counts = self.summary.statistics.channel_message_counts if self.summary.statistics else {}
        topics = {}
        for channel in self.summary.channels.values():
            schema = self.summary.schemas.get(channel.schema_id)
            name = schema.name if schema else ""
            encoding = schema.encoding if schema else ""
            expected = fmt.expected_schema(channel.topic)
            if expected is not None and (name != expected or encoding != "protobuf" or channel.message_encoding != "protobuf"):
                raise CaptureError(
                    f"unknown schema {name!r} (schema encoding {encoding!r}, message encoding"
                    f" {channel.message_encoding!r}); this topic must carry protobuf {expected}",
                    path=self.path,
                    topic=channel.topic,
                )
            topics[channel.topic] = (name, int(counts.get(channel.id, 0)))
        return topics

    def _read_metadata(self) -> fmt.CaptureMetadata:
        record = self._metadata_record(fmt.METADATA_RECORD)
        if record is None:
            raise CaptureError(f"no MCAP metadata record named {fmt.METADATA_RECORD!r}", path=self.path)
        try:
            return fmt.CaptureMetadata.from_record(record)
        except (KeyError, ValueError) as error:
            raise CaptureError(f"metadata record {fmt.METADATA_RECORD!r} is malformed: {error}", path=self.path) from None

    def _read_skeleton(self) -> Skeleton | None:
        record = self._metadata_record(fmt.SKELETON_RECORD)
        if record is None:
            return None
        try:
            return fmt.skeleton_from_record(record)
        except (KeyError, ValueError) as error:
            raise CaptureError(f"metadata record {fmt.SKELETON_RECORD!r} is malformed: {error}", path=self.path) from None

    def _metadata_record(self, name: str) -> dict[str, str] | None:
        for index in self.summary.metadata_indexes:
            if index.name == name:
                return dict(self._indexed_record(index.offset, Opcode.METADATA).metadata)
        return None

    def _indexed_record(self, offset: int, opcode: int) -> McapRecord:
        """The record at ``offset`` that the summary says is an ``opcode`` record, read within the limits."""
        _, body = chunks.read_record(self._file, offset, size=self.size, limits=self.limits, path=self.path, opcode=opcode)
        return chunks.parse_record(opcode, body, path=self.path, offset=offset)

    def _read_cameras(self) -> list[Camera]:
        image_cams = sorted(i for t in self.topics if t.endswith("/image") and (i := fmt.camera_index(t)) is not None)
        calib_cams = {i for t, (_, n) in self.topics.items() if t.endswith("/calibration") and n and (i := fmt.camera_index(t)) is not None}
        if not image_cams:
            raise CaptureError("no camera image topics (/cam{i}/image)", path=self.path)
        if image_cams != list(range(len(image_cams))):
            raise CaptureError(f"camera image topics are not numbered 0..C-1: cameras {image_cams}", path=self.path)
        for c in image_cams:
            if c not in calib_cams:
                raise CaptureError(f"camera cam{c} has images but no calibration", path=self.path, topic=fmt.calibration_topic(c))
        calibrations: dict[int, object] = {}
        transforms: dict[int, object] = {}
        topics = [fmt.calibration_topic(c) for c in image_cams] + [fmt.TF_TOPIC]
        for topic, message, _ in self._iter_decoded(topics, log_time_order=False):
            if topic == fmt.TF_TOPIC:
                index = fmt.camera_index(f"/{message.child_frame_id}/image")
                if index is not None:
                    transforms.setdefault(index, message)
            else:
                calibrations.setdefault(fmt.camera_index(topic), message)
        cameras = []
        for c in image_cams:
            if c not in transforms:
                raise CaptureError(f"camera cam{c} has no extrinsics (no transform world -> cam{c})", path=self.path, topic=fmt.TF_TOPIC)
            try:
                cameras.append(messages.camera_from_messages(c, calibrations[c], transforms[c]))
            except ValueError as error:
                raise CaptureError(f"camera cam{c}: {error}", path=self.path, topic=fmt.calibration_topic(c)) from None
        return cameras

    def _read_timestamps(self) -> np.ndarray:
        if not self.recovered:
            for index in self.summary.attachment_indexes:
                if index.name == fmt.TIMESTAMPS_ATTACHMENT:
                    return self._parse_timestamps(self._indexed_record(index.offset, Opcode.ATTACHMENT).data)
        # No frame-time attachment (another writer, or a recovered file): the frames are the times
        # at which every camera has an image.
        views: dict[int, set[int]] = defaultdict(set)
        topics = [fmt.image_topic(c) for c in range(len(self.cameras))]
        for channel, message in self._iter_raw(topics, log_time_order=False):
            views[message.log_time].add(fmt.camera_index(channel.topic))
        complete = sorted(t for t, cams in views.items() if len(cams) == len(self.cameras))
        if len(complete) < len(views):
            warnings.warn(
                f"{self.path}: no {fmt.TIMESTAMPS_ATTACHMENT!r} attachment; {len(views) - len(complete)} of"
                f" {len(views)} frame times lack a view from some camera and are left out",
                stacklevel=4,
            )
        return np.asarray(complete, dtype=np.int64)

    def _parse_timestamps(self, data: bytes) -> np.ndarray:
        name = fmt.TIMESTAMPS_ATTACHMENT
        if len(data) % 8:
            raise CaptureError(f"attachment {name!r} is {len(data)} bytes, not whole int64s", path=self.path)
        times = np.frombuffer(data, dtype="<i8").astype(np.int64)
        if len(times) == 0:
            raise CaptureError(f"attachment {name!r} holds no frame times: the capture has no frames", path=self.path)
        if np.any(np.diff(times) <= 0):
            raise CaptureError(f"attachment {name!r} does not hold increasing frame times", path=self.path)
        return times

    # ---- reading messages ----------------------------------------------------------------

    def _iter_raw(self, topics: list[str], *, log_time_order: bool, at: int | None = None) -> Iterator[tuple[Channel, Message]]:
        """(channel, message) on ``topics`` (at log time ``at`` only, if given), in log-time order
        or in file order, from the chunks whose index says they may hold them."""
        wanted = {i for i, channel in self.summary.channels.items() if channel.topic in topics}
        candidates = [
            index
            for index in self.summary.chunk_indexes
            if (at is None or index.message_start_time <= at <= index.message_end_time)
            and (not index.message_index_offsets or wanted.intersection(index.message_index_offsets))
        ]

        def messages_of(index: ChunkIndex) -> list[tuple[Channel, Message]]:
            records = self._chunk_messages(index, topics, at)
            return [
                (self.summary.channels[r.channel_id], r)
                for r in records
                if isinstance(r, Message) and r.channel_id in wanted and (at is None or r.log_time == at)
            ]

        if not log_time_order:
            for index in sorted(candidates, key=lambda c: c.chunk_start_offset):
                yield from messages_of(index)
            return
        # Chunks may overlap in time: a chunk is opened when the earliest pending message is no
        # earlier than its start, so at most the overlapping chunks are held at once.
        heap: list[tuple[int, int, int, object]] = [(c.message_start_time, c.chunk_start_offset, -1, c) for c in candidates]
        heapq.heapify(heap)
        while heap:
            _, offset, position, item = heapq.heappop(heap)
            if position >= 0:
                yield item
                continue
            for k, pair in enumerate(messages_of(item)):
                heapq.heappush(heap, (pair[1].log_time, offset, k, pair))

    def _chunk_messages(self, index: ChunkIndex, topics: list[str], at: int | None) -> list[McapRecord]:
        """The records of one chunk; a damaged chunk is a CaptureError naming the topic and frame it would have given."""
        try:
            return self.chunk_records(index)
        except CaptureError as error:
            held = {self.summary.channels[i].topic for i in index.message_index_offsets if i in self.summary.channels}
            named = [t for t in topics if t in held] or topics
            if at is not None:
                frame = self._frame_of_time.get(at)
            elif len(self.timestamps_ns):
                first = int(np.searchsorted(self.timestamps_ns, index.message_start_time))
                frame = first if first < len(self.timestamps_ns) else None
            else:
                frame = None
            held_note = f" (the chunk holds {', '.join(sorted(held))})" if len(held) > 1 else ""
            raise CaptureError(error.message + held_note, path=self.path, topic=named[0], frame=frame, offset=error.offset) from None

    def _iter_decoded(self, topics: list[str], *, log_time_order: bool, at: int | None = None) -> Iterator[tuple[str, object, int]]:
        """(topic, decoded protobuf message, log_time) for the known topics asked for."""
        for channel, message in self._iter_raw(topics, log_time_order=log_time_order, at=at):
            yield channel.topic, self._decode(channel.topic, message), message.log_time

    def _decode(self, topic: str, message: Message) -> object:
        cls = MESSAGE_CLASSES[fmt.expected_schema(topic)]
        try:
            return cls.FromString(message.data)
        except DecodeError as error:
            raise CaptureError(
                f"message does not decode as {cls.DESCRIPTOR.full_name}: {error}",
                path=self.path,
                topic=topic,
                frame=self._frame_of_time.get(message.log_time),
            ) from None

    def stream_chunks(self) -> Iterator[chunks.StreamedChunk]:
        """Every chunk as a streaming reader finds it, in file order (``chunks.stream_chunks``)."""
        return chunks.stream_chunks(self._file, self.size, limits=self.limits, path=self.path)

    def chunk_records(self, chunk_index: ChunkIndex) -> list[McapRecord]:
        """The records inside one chunk of ``summary.chunk_indexes``: the chunk record must agree
        with its index entry, stay within ``self.limits`` and pass its CRC, else CaptureError."""
        offset = chunk_index.chunk_start_offset
        _, body = chunks.read_record(self._file, offset, size=self.size, limits=self.limits, path=self.path, opcode=Opcode.CHUNK)
        chunk = chunks.parse_chunk(body, path=self.path, offset=offset)
        disagreements = chunks.index_disagreements(chunk_index, chunk, 9 + len(body))
        if disagreements:
            raise CaptureError(
                f"the chunk record disagrees with its chunk index entry ({'; '.join(disagreements)})", path=self.path, offset=offset
            )
        return chunks.chunk_records(chunk, limits=self.limits, path=self.path, offset=offset)

    # ---- frames --------------------------------------------------------------------------

    @property
    def frame_count(self) -> int:
        return len(self.timestamps_ns)

    def __len__(self) -> int:
        return self.frame_count

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame, seconds."""
        return float(self.timestamps_ns[-1] - self.timestamps_ns[0]) / 1e9 if self.frame_count else 0.0

    def _frame_topics(self) -> list[str]:
        return [fmt.image_topic(c) for c in range(len(self.cameras))] + [fmt.SKELETON_TOPIC, fmt.LABELS_TOPIC]

    def _check_index(self, index: int) -> int:
        if not -self.frame_count <= index < self.frame_count:
            raise IndexError(f"{self.path}: frame {index} out of range (the capture has {self.frame_count} frames)")
        return index % self.frame_count

    def frame(self, index: int) -> Frame:
        """Frame ``index`` (negative counts from the end), read through the chunk index."""
        index = self._check_index(index)
        t = int(self.timestamps_ns[index])
        decoded = [(topic, msg) for topic, msg, _ in self._iter_decoded(self._frame_topics(), log_time_order=False, at=t)]
        return self._assemble(index, t, decoded)

    def encoded_images(self, index: int) -> list[bytes]:
        """The JPEG/PNG bytes of frame ``index``, one per camera, without decoding them."""
        index = self._check_index(index)
        t = int(self.timestamps_ns[index])
        topics = [fmt.image_topic(c) for c in range(len(self.cameras))]
        decoded = [(topic, msg) for topic, msg, _ in self._iter_decoded(topics, log_time_order=False, at=t)]
        return self._assemble(index, t, decoded).encoded_images

    def __getitem__(self, index: int) -> Frame:
        return self.frame(index)

    def __iter__(self) -> Iterator[Frame]:
        """All frames in order, streaming through the chunks once."""
        pending: list[tuple[str, object]] = []
        current: int | None = None
        for topic, message, log_time in self._iter_decoded(self._frame_topics(), log_time_order=True):
            if log_time not in self._frame_of_time:
                continue
            if current is not None and log_time != current:
                yield self._assemble(self._frame_of_time[current], current, pending)
                pending = []
            current = log_time
            pending.append((topic, message))
        if current is not None:
            yield self._assemble(self._frame_of_time[current], current, pending)

    def _assemble(self, index: int, timestamp_ns: int, decoded: Iterable[tuple[str, object]]) -> Frame:
        images: dict[int, list[bytes]] = defaultdict(list)
        pose = label = None
        for topic, message in decoded:
            if topic == fmt.SKELETON_TOPIC:
                pose = self._pose(message, index)
            elif topic == fmt.LABELS_TOPIC:
                label = messages.label_from_message(message)
            else:
                images[fmt.camera_index(topic)].append(message.data)
        for c in range(len(self.cameras)):
            if len(images[c]) != 1:
                what = "no image" if not images[c] else f"{len(images[c])} images"
                raise CaptureError(
                    f"{what} from camera cam{c} at this frame's time {timestamp_ns} ns (a frame missing a view)",
                    path=self.path,
                    topic=fmt.image_topic(c),
                    frame=index,
                )
        return Frame(
            index=index,
            timestamp_ns=timestamp_ns,
            encoded_images=[images[c][0] for c in range(len(self.cameras))],
            pose=pose,
            label=label,
            _path=self.path,
            _sizes=[(cam.width, cam.height) for cam in self.cameras],
        )

    def _pose(self, message: object, index: int) -> fmt.FramePose:
        try:
            return messages.pose_from_message(message)
        except ValueError as error:
            raise CaptureError(str(error), path=self.path, topic=fmt.SKELETON_TOPIC, frame=index) from None

    # ---- whole-capture views ---------------------------------------------------------------

    def poses(self) -> PoseArrays:
        """All ground truth as arrays (see ``PoseArrays``); CaptureError if a frame has none."""
        found: dict[int, fmt.FramePose] = {}
        for _, message, log_time in self._iter_decoded([fmt.SKELETON_TOPIC], log_time_order=False):
            index = self._frame_of_time.get(log_time)
            if index is not None:
                found[index] = self._pose(message, index)
        missing = [i for i in range(self.frame_count) if i not in found]
        if missing:
            raise CaptureError(
                f"{len(missing)} of {self.frame_count} frames have no ground-truth pose",
                path=self.path,
                topic=fmt.SKELETON_TOPIC,
                frame=missing[0],
            )
        ordered = [found[i] for i in range(self.frame_count)]
        return PoseArrays(
            np.stack([p.local_rotations for p in ordered]),
            np.stack([p.positions for p in ordered]),
            np.stack([p.root_position for p in ordered]),
            np.stack([p.bone_offsets for p in ordered]),
        )

    @property
    def has_poses(self) -> bool:
        return self.topics.get(fmt.SKELETON_TOPIC, ("", 0))[1] > 0

    def labels(self) -> list[fmt.FrameLabel]:
        """One label per frame; a frame without one gets ``FrameLabel()`` (pose_class -1)."""
        found: dict[int, fmt.FrameLabel] = {}
        for _, message, log_time in self._iter_decoded([fmt.LABELS_TOPIC], log_time_order=False):
            index = self._frame_of_time.get(log_time)
            if index is not None:
                found[index] = messages.label_from_message(message)
        return [found.get(i, fmt.FrameLabel()) for i in range(self.frame_count)]

    @cached_property
    def digest(self) -> str:
        """Hex SHA-256 of every byte of the file, read in 4 MiB blocks: the key of whatever is
        computed from the capture, so a flipped byte anywhere (compressed chunk data included)
        gives another key. (Hashing only the summary and the chunks' CRCs missed a flip in
        compressed data, whose CRC is of the uncompressed records.)"""
        self._file.seek(0)
        return hashlib.file_digest(self._file, "sha256").hexdigest()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Capture:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Capture({str(self.path)!r}, frames={self.frame_count}, cameras={len(self.cameras)})"


def open_capture(path: str | Path, *, recover: bool = False, limits: ReadLimits | None = None) -> Capture:
    """Open a capture file.

    Raises CaptureError (naming the file, and the topic, frame or byte offset where known) for
    a file that is not a capture, is truncated, lacks its summary or has a damaged one, holds no
    frames, or whose cameras, schemas or metadata are malformed. With ``recover=True`` a file
    without a usable summary is read as far as it is intact, with a warning. ``limits`` bounds
    what is inflated (default: ``conf/capture.yaml``, see ``mvvbench.capture.chunks``).
    """
    return Capture(path, recover=recover, limits=limits)


def _parse_summary(section: bytes) -> Summary:
    """The Summary of the bytes from the summary section's start through the closing magic."""
    summary = Summary()
    kinds = {Schema: summary.schemas, Channel: summary.channels}
    lists = {AttachmentIndex: summary.attachment_indexes, ChunkIndex: summary.chunk_indexes, MetadataIndex: summary.metadata_indexes}
    for record in StreamReader(io.BytesIO(section), skip_magic=True, record_size_limit=len(section)).records:
        if isinstance(record, Statistics):
            summary.statistics = record
        elif type(record) in kinds:
            kinds[type(record)][record.id] = record
        elif type(record) in lists:
            lists[type(record)].append(record)
        elif isinstance(record, Footer):
            break
    return summary
