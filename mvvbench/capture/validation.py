"""Check a whole capture: one pass over every chunk, reporting every problem found.

Checks: the metadata against the cameras; that both a streaming reader (record by record
from the start, ``chunks.stream_chunks``) and the indexed reader (through the chunk index)
accept the file and find the same chunks; each chunk's size limits, decompression and CRC; every frame
has exactly one image per camera whose JPEG/PNG header is sane and matches the calibrated
size (and, with ``decode_images``, decodes); no message lies outside the frame times; ground
truth and labels are on every frame or on none; every pose decodes, its quaternions are unit
and its positions agree with forward kinematics of its offsets, rotations and root.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from google.protobuf.message import DecodeError
from mcap.records import ChunkIndex, McapRecord, Message

from mvvbench.capture import chunks, messages
from mvvbench.capture import format as fmt
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.images import checked_header
from mvvbench.capture.reader import Capture
from mvvbench.capture.schemas import MESSAGE_CLASSES
from mvvbench.skeleton.kinematics import forward_kinematics_per_frame

FK_TOLERANCE_M = 1e-4
"""Stored joint positions may differ from forward kinematics of the stored rotations by this much."""


@dataclass
class ValidationReport:
    """The outcome of :func:`validate_capture`: ``ok`` when ``problems`` is empty."""

    path: Path
    frames_checked: int
    problems: list[CaptureError] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def __str__(self) -> str:
        if self.ok:
            return f"{self.path}: valid ({self.frames_checked} frames checked)"
        lines = [f"{self.path}: INVALID, {len(self.problems)} problems ({self.frames_checked} frames checked)"]
        lines += [f"  - {p.location + ': ' if p.location else ''}{p.message}" for p in self.problems]
        return "\n".join(lines)


class _Collector:
    """Problems found so far; caps repeats of one kind so a broken file gives a readable report."""

    max_per_kind = 5

    def __init__(self, path: Path) -> None:
        self.path = path
        self.problems: list[CaptureError] = []
        self._kinds: dict[str, int] = defaultdict(int)

    def add(self, kind: str, message: str, **where: object) -> None:
        self.add_error(kind, CaptureError(message, path=self.path, **where))

    def add_error(self, kind: str, error: CaptureError) -> None:
        self._kinds[kind] += 1
        if self._kinds[kind] <= self.max_per_kind:
            self.problems.append(error)
        elif self._kinds[kind] == self.max_per_kind + 1:
            self.problems.append(CaptureError(f"(further problems of this kind not listed: {kind})", path=self.path))


def validate_capture(capture: Capture, *, decode_images: bool = False) -> ValidationReport:
    """Check ``capture`` in one pass over its chunks; see the module docstring."""
    out = _Collector(capture.path)
    if capture.recovered:
        out.add("damage", "the file is damaged (opened with recover=True): only its intact part was checked")
    _check_metadata(capture, out)
    frame_of_time = {int(t): i for i, t in enumerate(capture.timestamps_ns)}
    sizes = [(c.width, c.height) for c in capture.cameras]
    views = np.zeros((capture.frame_count, len(capture.cameras)), dtype=np.int64)
    poses: dict[int, fmt.FramePose] = {}
    labelled = np.zeros(capture.frame_count, dtype=bool)
    channels = capture.summary.channels
    for offset, records in _chunks_of_both_readers(capture, out):
        for record in records:
            if not isinstance(record, Message) or record.channel_id not in channels:
                continue
            topic = channels[record.channel_id].topic
            schema = fmt.expected_schema(topic)
            if schema is None or topic in (fmt.TF_TOPIC, fmt.SKELETON_SCENE_TOPIC) or topic.endswith("/calibration"):
                continue
            index = frame_of_time.get(record.log_time)
            if index is None:
                out.add("time", f"message at log_time {record.log_time} ns is at no frame time", topic=topic, offset=offset)
                continue
            where = dict(topic=topic, frame=index)
            try:
                message = MESSAGE_CLASSES[schema].FromString(record.data)
            except DecodeError as error:
                out.add("decode", f"message does not decode as {schema}: {error}", **where)
                continue
            camera = fmt.camera_index(topic)
            if camera is not None:
                if camera >= len(sizes):
                    continue
                views[index, camera] += 1
                _check_image(capture.path, message.data, sizes[camera], decode_images, out, **where)
            elif topic == fmt.SKELETON_TOPIC:
                try:
                    poses[index] = messages.pose_from_message(message)
                except ValueError as error:
                    out.add("pose", str(error), **where)
            elif topic == fmt.LABELS_TOPIC:
                labelled[index] = True
    _check_views(views, out)
    _check_presence("ground-truth pose", fmt.SKELETON_TOPIC, np.isin(np.arange(capture.frame_count), list(poses)), out)
    _check_presence("label", fmt.LABELS_TOPIC, labelled, out)
    _check_kinematics(poses, out)
    return ValidationReport(capture.path, capture.frame_count, out.problems)


def _chunks_of_both_readers(capture: Capture, out: _Collector) -> Iterator[tuple[int, list[McapRecord]]]:
    """(offset, records) of every readable chunk, each inflated once. The streaming walk reads
    them in file order; each must agree with its chunk index entry. Chunks the walk did not
    reach (it stopped at damage) or the index names where the walk found none are read through
    the index. Every disagreement or refusal is a problem."""
    indexed: dict[int, ChunkIndex] = {c.chunk_start_offset: c for c in capture.summary.chunk_indexes}
    seen: set[int] = set()
    try:
        for streamed in capture.stream_chunks():
            seen.add(streamed.offset)
            index = indexed.get(streamed.offset)
            if index is None:
                if not capture.recovered:
                    out.add("index", "the streaming reader finds a chunk here that the chunk index lacks", offset=streamed.offset)
            else:
                disagreements = chunks.index_disagreements(index, streamed.chunk, streamed.length)
                if disagreements:
                    out.add(
                        "index",
                        f"the chunk record disagrees with its chunk index entry ({'; '.join(disagreements)})",
                        offset=streamed.offset,
                    )
            if streamed.problem is not None:
                out.add_error("chunk", streamed.problem)
            elif index is not None or not capture.recovered:
                yield streamed.offset, streamed.records
        walk_complete = True
    except CaptureError as error:
        walk_complete = False
        if not capture.recovered:
            out.problems.append(
                CaptureError(f"the streaming reader refuses the file: {error.message}", path=capture.path, offset=error.offset)
            )
    for offset, index in indexed.items():
        if offset in seen:
            continue
        if walk_complete:
            out.add("index", "the chunk index names a chunk here where the streaming reader finds none", offset=offset)
        try:
            records = capture.chunk_records(index)
        except CaptureError as error:
            out.add_error("chunk", error)
            continue
        yield offset, records


def _check_metadata(capture: Capture, out: _Collector) -> None:
    if capture.metadata.camera_count != len(capture.cameras):
        out.add("metadata", f"metadata says {capture.metadata.camera_count} cameras, the file has {len(capture.cameras)}")
    for c, camera in enumerate(capture.cameras):
        count = capture.topics.get(fmt.calibration_topic(c), ("", 0))[1]
        if count > 1:
            out.add("calibration", f"{count} calibration messages for a static camera", topic=fmt.calibration_topic(c))
        if not np.isfinite(camera.project(capture.metadata.volume_min[None] * 0 + _volume_centre(capture))).all():
            out.add("calibration", "the capture volume's centre is behind this camera", topic=fmt.calibration_topic(c))


def _volume_centre(capture: Capture) -> np.ndarray:
    return (capture.metadata.volume_min + capture.metadata.volume_max) / 2


def _check_image(path: Path, data: bytes, size: tuple[int, int], decode: bool, out: _Collector, *, topic: str, frame: int) -> None:
    try:
        checked_header(data, path=path, topic=topic, frame=frame, expected_size=size)
    except CaptureError as error:
        out.problems.append(error)
        return
    if decode and cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR) is None:
        out.add("image", "image bytes do not decode (corrupt JPEG/PNG data)", topic=topic, frame=frame)


def _check_views(views: np.ndarray, out: _Collector) -> None:
    for frame, camera in zip(*np.nonzero(views != 1), strict=True):
        count = views[frame, camera]
        what = "no image" if count == 0 else f"{count} images"
        out.add("view", f"{what} from camera cam{camera} (a frame missing a view)", topic=fmt.image_topic(int(camera)), frame=int(frame))


def _check_presence(what: str, topic: str, present: np.ndarray, out: _Collector) -> None:
    if present.any() and not present.all():
        missing = np.flatnonzero(~present)
        out.add("presence", f"{len(missing)} of {len(present)} frames have no {what} (others do)", topic=topic, frame=int(missing[0]))


def _check_kinematics(poses: dict[int, fmt.FramePose], out: _Collector) -> None:
    if not poses:
        return
    frames = sorted(poses)
    offsets = np.stack([poses[i].bone_offsets for i in frames])
    rotations = np.stack([poses[i].local_rotations for i in frames])
    roots = np.stack([poses[i].root_position for i in frames])
    stored = np.stack([poses[i].positions for i in frames])
    computed, _ = forward_kinematics_per_frame(offsets, rotations, roots)
    error = np.linalg.norm(computed - stored, axis=-1).max(axis=1)
    for k in np.flatnonzero(error > FK_TOLERANCE_M):
        out.add(
            "kinematics",
            f"joint positions differ from forward kinematics of the stored rotations by {error[k] * 1000:.2f} mm"
            " (quaternion order or offsets wrong?)",
            topic=fmt.SKELETON_TOPIC,
            frame=frames[k],
        )
