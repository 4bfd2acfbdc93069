"""Small captures for the capture tests: coloured rectangles seen by a ring of cameras, and poses
from the standard skeleton's forward kinematics; plus a rewriter that damages a valid file."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from scipy.spatial.transform import Rotation

from mvvbench.capture.camera import Camera
from mvvbench.capture.format import CaptureMetadata, FrameLabel, FramePose
from mvvbench.capture.writer import CaptureWriter
from mvvbench.skeleton.joints import NUM_JOINTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics

FRAME_PERIOD_NS = 40_000_000  # 25 Hz


def ring_cameras(count: int = 3, *, width: int = 40, height: int = 30, distorted: bool = True) -> list[Camera]:
    """``count`` cameras on a 2.5 m ring at 1.6 m height looking at (0, 0, 1), OpenCV distortion."""
    cameras = []
    for i, angle in enumerate(np.linspace(0, 2 * np.pi, count, endpoint=False)):
        dist = np.array([0.05 * (i + 1), -0.01, 0.001, -0.0005, 0.002]) if distorted else None
        eye = np.array([2.5 * np.cos(angle), 2.5 * np.sin(angle), 1.6])
        cameras.append(Camera.look_at(f"cam{i}", eye, np.array([0.0, 0.0, 1.0]), focal_px=35.0, width=width, height=height, dist=dist))
    return cameras


def metadata(camera_count: int, **changes: object) -> CaptureMetadata:
    fields = dict(
        dataset="unit",
        generator="tests",
        generator_version="1",
        seed=7,
        volume_min=[-1.5, -1.5, 0.0],
        volume_max=[1.5, 1.5, 2.2],
        frame_rate=25.0,
        camera_count=camera_count,
        sequence="seq0",
        extra={"performers": "p0"},
    )
    fields.update(changes)
    return CaptureMetadata(**fields)


def rectangle_image(camera: int, frame: int, width: int, height: int) -> np.ndarray:
    """A BGR image: a coloured rectangle whose colour and place depend on camera and frame."""
    image = np.full((height, width, 3), (200, 60, 20), dtype=np.uint8)
    x0, y0 = 2 + 3 * frame % (width // 2), 2 + 2 * camera % (height // 2)
    image[y0 : y0 + height // 3, x0 : x0 + width // 3] = (30 + 40 * camera, 200 - 20 * frame % 200, 90)
    return image


def random_poses(frames: int, seed: int = 0) -> list[FramePose]:
    """Poses of the standard skeleton: random local rotations up to ~30 degrees, root moving in x."""
    rng = np.random.default_rng(seed)
    skeleton = Skeleton.standard(1.7)
    rotvec = rng.normal(scale=0.3, size=(frames, NUM_JOINTS, 3))
    local = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat(scalar_first=True).reshape(frames, NUM_JOINTS, 4)
    local[local[..., 0] < 0] *= -1
    root = np.stack([np.linspace(0, 0.3, frames), np.zeros(frames), np.full(frames, 0.9)], axis=1)
    positions, _ = forward_kinematics(skeleton, local, root)
    return [FramePose(local[f], positions[f], root[f], skeleton.offsets) for f in range(frames)]


@dataclass
class SmallCapture:
    path: Path
    cameras: list[Camera]
    images: list[list[np.ndarray]]
    poses: list[FramePose]
    labels: list[FrameLabel]
    timestamps_ns: list[int]


def write_small_capture(
    path: Path,
    *,
    frames: int = 4,
    cameras: int = 3,
    image_format: str = "png",
    with_pose: bool = True,
    chunk_size: int = 1 << 20,
    compression: str = "zstd",
) -> SmallCapture:
    rig = ring_cameras(cameras)
    poses = random_poses(frames)
    labels = [FrameLabel(f % 2, f"pose_{f % 2}", "p0", "seq0") for f in range(frames)]
    times = [1_000 + f * FRAME_PERIOD_NS for f in range(frames)]
    images = [[rectangle_image(c, f, cam.width, cam.height) for c, cam in enumerate(rig)] for f in range(frames)]
    with CaptureWriter(
        path,
        metadata=metadata(cameras),
        cameras=rig,
        skeleton=Skeleton.standard(1.7),
        image_format=image_format,
        chunk_size=chunk_size,
        compression=compression,
    ) as writer:
        for f in range(frames):
            writer.write_frame(times[f], images[f], pose=poses[f] if with_pose else None, label=labels[f])
    return SmallCapture(path, rig, images, poses, labels, times)


MessageEdit = Callable[[str, int, bytes], bytes | None]
"""(topic, log_time, data) -> new data, or None to drop the message."""


def rewrite_capture(
    source: Path,
    target: Path,
    *,
    edit: MessageEdit | None = None,
    schema_names: dict[str, str] | None = None,
    finish: bool = True,
    keep_metadata: bool = True,
) -> None:
    """Copy ``source`` to ``target`` message by message through mcap's own writer, editing or
    dropping messages, renaming the schema of some topics, dropping the metadata records, or
    leaving the writer unfinished."""
    schema_names = schema_names or {}
    with open(source, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata_records = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()] if keep_metadata else []
        attachments = list(reader.iter_attachments())
        out = open(target, "wb")
        writer = Writer(out, chunk_size=1 << 14, compression=CompressionType.ZSTD)
        writer.start()
        for name, record in metadata_records:
            writer.add_metadata(name, record)
        schema_ids, channel_ids = {}, {}
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            key = (schema.id, schema_names.get(channel.topic, schema.name))
            if key not in schema_ids:
                schema_ids[key] = writer.register_schema(key[1], schema.encoding, schema.data)
            channel_ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schema_ids[key])
        for _, channel, message in reader.iter_messages(log_time_order=True):
            data = message.data if edit is None else edit(channel.topic, message.log_time, message.data)
            if data is not None:
                writer.add_message(channel_ids[channel.id], message.log_time, data, message.publish_time)
        for attachment in attachments:
            writer.add_attachment(attachment.create_time, attachment.log_time, attachment.name, attachment.media_type, attachment.data)
        if finish:
            writer.finish()
        else:
            writer.flush()
        out.close()
