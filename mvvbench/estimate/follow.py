"""The live case: estimate frames as they are appended to a capture being written.

:class:`GrowingCapture` reads a capture file while its writer appends to it. ``CaptureWriter``
writes to a hidden ``.<name>.<pid>.partial`` beside the final path and renames it at close, so
the reader follows that file until the final one appears (the same bytes). Each poll reads the
bytes appended since the last one and parses the complete MCAP records among them (a record
cut by the end of the file waits for the next poll): the metadata record, the cameras'
calibration and transforms, then per frame its views (complete when every camera's image at
one time has arrived) and ground truth. A frame becomes readable when the writer flushes the
chunk that holds it: the writer's ``chunk_size`` sets how many frames arrive together.

:func:`follow` estimates each frame as it completes (a batch of one) and times each stage.
"""

from __future__ import annotations

import io
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Metadata

from mvvbench.capture import chunks, messages
from mvvbench.capture import format as fmt
from mvvbench.capture.camera import Camera
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.schemas import MESSAGE_CLASSES
from mvvbench.estimate.estimator import STAGES, Estimates, Estimator, StageTimes

_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = 9  # opcode u8, length u64


@dataclass
class LiveFrame:
    """A frame read from a growing capture: ``seen_s`` is the ``time.perf_counter()`` when it became readable."""

    index: int
    timestamp_ns: int
    encoded_images: list[bytes]
    seen_s: float


@dataclass
class GrowingCapture:
    """A capture read while it is written (module docstring); call :meth:`poll` repeatedly."""

    path: Path
    metadata: fmt.CaptureMetadata | None = None
    skeleton: Any = None
    cameras: list[Camera] | None = None
    finished: bool = False
    poses: dict[int, fmt.FramePose] = field(default_factory=dict)  # by frame time, ns
    frames_seen: int = 0
    bytes_read: int = 0
    _file: Any = None
    _buffer: bytearray = field(default_factory=bytearray)
    _started: bool = False
    _channels: dict[int, str] = field(default_factory=dict)
    _calibrations: dict[int, Any] = field(default_factory=dict)
    _transforms: dict[int, Any] = field(default_factory=dict)
    _views: dict[int, dict[int, bytes]] = field(default_factory=lambda: defaultdict(dict))

    def _source(self) -> Path | None:
        if self.path.is_file():
            return self.path
        partial = sorted(self.path.parent.glob(f".{self.path.name}.*.partial"), key=lambda p: p.stat().st_mtime)
        return partial[-1] if partial else None

    def poll(self) -> list[LiveFrame]:
        """The frames completed by the bytes appended since the last poll."""
        if self._file is None:
            source = self._source()
            if source is None:
                return []
            self._file = open(source, "rb")
        data = self._file.read()
        if not data:
            return []
        self._buffer += data
        self.bytes_read += len(data)
        if not self._started:
            if len(self._buffer) < len(_MAGIC):
                return []
            if bytes(self._buffer[: len(_MAGIC)]) != _MAGIC:
                raise CaptureError("not an MCAP file (bad magic at the start)", path=self.path, offset=0)
            del self._buffer[: len(_MAGIC)]
            self._started = True
        frames: list[LiveFrame] = []
        for opcode, body in self._complete_records():
            self._record(opcode, body, frames)
        return frames

    def _complete_records(self) -> Iterator[tuple[int, bytes]]:
        start = 0
        while len(self._buffer) - start >= _RECORD_HEADER and not self.finished:
            opcode = self._buffer[start]
            length = int.from_bytes(self._buffer[start + 1 : start + _RECORD_HEADER], "little")
            end = start + _RECORD_HEADER + length
            if end > len(self._buffer):
                break
            yield opcode, bytes(self._buffer[start + _RECORD_HEADER : end])
            start = end
        del self._buffer[:start]

    def _record(self, opcode: int, body: bytes, frames: list[LiveFrame]) -> None:
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.CHUNK:
            chunk = chunks.parse_chunk(body, path=self.path, offset=None)  # bounded, CRC-checked (issue 10)
            for record in chunks.chunk_records(chunk, limits=chunks.configured_limits(), path=self.path, offset=None):
                self._inner(record, frames)
        elif opcode == Opcode.METADATA:
            self._inner(Metadata.read(stream), frames)
        elif opcode == Opcode.CHANNEL:
            self._inner(Channel.read(stream), frames)
        elif opcode == Opcode.MESSAGE:
            self._inner(Message.read(stream), frames)
        elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
            self.finished = True

    def _inner(self, record: Any, frames: list[LiveFrame]) -> None:
        if isinstance(record, Metadata):
            if record.name == fmt.METADATA_RECORD:
                self.metadata = fmt.CaptureMetadata.from_record(dict(record.metadata))
            elif record.name == fmt.SKELETON_RECORD:
                self.skeleton = fmt.skeleton_from_record(dict(record.metadata))
        elif isinstance(record, Channel):
            self._channels[record.id] = record.topic
        elif isinstance(record, Message):
            self._message(self._channels.get(record.channel_id, ""), record, frames)

    def _message(self, topic: str, record: Message, frames: list[LiveFrame]) -> None:
        schema = fmt.expected_schema(topic)
        if schema is None:
            return
        if schema == fmt.SCHEMA_COMPRESSED_IMAGE:
            views = self._views[record.log_time]
            views[fmt.camera_index(topic)] = MESSAGE_CLASSES[schema].FromString(record.data).data
            if self.metadata is not None and len(views) == self.metadata.camera_count:
                self._cameras_ready()
                del self._views[record.log_time]
                images = [views[c] for c in range(self.metadata.camera_count)]
                frames.append(LiveFrame(self.frames_seen, record.log_time, images, time.perf_counter()))
                self.frames_seen += 1
            return
        message = MESSAGE_CLASSES[schema].FromString(record.data)
        if topic == fmt.TF_TOPIC:
            index = fmt.camera_index(f"/{message.child_frame_id}/image")
            if index is not None:
                self._transforms.setdefault(index, message)
        elif schema == fmt.SCHEMA_CAMERA_CALIBRATION:
            self._calibrations.setdefault(fmt.camera_index(topic), message)
        elif topic == fmt.SKELETON_TOPIC:
            self.poses[record.log_time] = messages.pose_from_message(message)

    def _cameras_ready(self) -> None:
        if self.cameras is not None:
            return
        count = self.metadata.camera_count
        missing = [c for c in range(count) if c not in self._calibrations or c not in self._transforms]
        if missing:
            raise CaptureError(f"images arrived before the calibration of cameras {missing}", path=self.path)
        self.cameras = [messages.camera_from_messages(c, self._calibrations[c], self._transforms[c]) for c in range(count)]

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


@dataclass
class FrameResult:
    """One followed frame: its estimate, the seconds per stage, and the latency from readable to estimated (s)."""

    frame: LiveFrame
    estimates: Estimates
    bone_offsets: np.ndarray
    stage_s: dict[str, float]
    latency_s: float


def follow(
    path: str | Path,
    estimator: Estimator,
    on_frame: Callable[[FrameResult, GrowingCapture], None],
    *,
    poll_s: float = 0.05,
    idle_timeout_s: float = 30.0,
    max_frames: int | None = None,
) -> GrowingCapture:
    """Estimate each frame of the capture at ``path`` as it is written, until the writer finishes
    the file, nothing is appended for ``idle_timeout_s`` seconds, or ``max_frames`` were estimated.

    ``on_frame`` gets each :class:`FrameResult` as soon as it exists. Returns the reader (its
    metadata, cameras and the ground truth it saw).
    """
    from mvvbench.volume.features import representation_config
    from mvvbench.volume.pipeline import FrontEnd

    config = representation_config(estimator.representation)
    if config.matte_source != "blue_dominance":
        raise ValueError(
            f"--follow needs representation.matte.source blue_dominance (a background matte is fitted"
            f" on frames of the whole capture); this model uses {config.matte_source!r}"
        )
    reader = GrowingCapture(Path(path))
    front = None
    last_growth, last_size = time.monotonic(), 0
    done = 0
    try:
        while not reader.finished and (max_frames is None or done < max_frames):
            frames = reader.poll()
            if reader.bytes_read != last_size:
                last_growth, last_size = time.monotonic(), reader.bytes_read
            for frame in frames:
                if front is None:
                    front = FrontEnd(reader.cameras, reader.metadata.volume_min, reader.metadata.volume_max, config)
                times = StageTimes()
                histogram, centroid = estimator.frame_volume(front, frame.encoded_images, times)
                skeleton = reader.skeleton.offsets if reader.skeleton is not None else estimator.skeleton
                bones = np.asarray(skeleton, dtype=np.float64)[None]
                estimates = estimator.estimate(histogram[None], centroid[None], bones, times)
                on_frame(FrameResult(frame, estimates, bones[0], dict(times.seconds), time.perf_counter() - frame.seen_s), reader)
                done += 1
                if max_frames is not None and done >= max_frames:
                    break
            if time.monotonic() - last_growth > idle_timeout_s:
                break
            if not frames:
                time.sleep(poll_s)
    finally:
        reader.close()
    return reader


def latency_summary(results: list[FrameResult]) -> dict[str, dict[str, float]]:
    """Per stage (``STAGES``, then ``total``): median and 95th percentile milliseconds over the frames."""
    summary = {}
    for stage in (*STAGES, "total"):
        values = np.array([r.latency_s if stage == "total" else r.stage_s[stage] for r in results]) * 1e3
        if len(values):
            summary[stage] = {"median_ms": float(np.median(values)), "p95_ms": float(np.percentile(values, 95))}
    return summary
