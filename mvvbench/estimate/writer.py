"""Estimates out: an MCAP file Foxglove shows beside the capture, and a BVH.

The MCAP holds, per frame at the frame's capture time (``log_time``): ``/estimate/skeleton``
(``mvvbench.SkeletonPose``, the schema of the capture's ``/mocap/skeleton``; a regression's estimates
carry no ``local_rotation``) and ``/estimate/skeleton_scene`` (a ``foxglove.SceneUpdate`` drawn in blue
and magenta, where the capture's ground truth is orange and green). Optionally the input views
(``/cam{c}/image`` with ``/cam{c}/calibration`` and ``/tf``) and the ground truth
(``/mocap/skeleton``, ``/mocap/skeleton_scene``) are copied, so one file shows both skeletons
over the images.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from mcap.writer import CompressionType
from mcap_protobuf.writer import Writer as ProtobufWriter

from mvvbench.capture import format as fmt
from mvvbench.capture import messages
from mvvbench.capture.camera import Camera
from mvvbench.capture.images import read_header

ESTIMATE_TOPIC = "/estimate/skeleton"
ESTIMATE_SCENE_TOPIC = "/estimate/skeleton_scene"
ESTIMATE_ENTITY = "estimate"
JOINT_COLOUR = Color(r=0.15, g=0.45, b=1.0, a=1.0)  # ground truth joints are orange
BONE_COLOUR = Color(r=0.85, g=0.2, b=0.85, a=1.0)  # ground truth bones are green
_IDENTITY = np.tile([1.0, 0.0, 0.0, 0.0], (21, 1))


def _frame_pose(positions: np.ndarray, rotations: np.ndarray | None, bone_offsets: np.ndarray) -> fmt.FramePose:
    """A FramePose of an estimate; without rotations (a regression) identity ones stand in (and are not written)."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (21, 3):
        raise ValueError(f"expected positions (21, 3) metres, got {positions.shape}")
    q = _IDENTITY if rotations is None else np.asarray(rotations, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return fmt.FramePose(local_rotations=q, positions=positions, root_position=positions[0], bone_offsets=bone_offsets)


def estimate_messages(
    frame_index: int, timestamp_ns: int, positions: np.ndarray, rotations: np.ndarray | None, bone_offsets: np.ndarray
) -> tuple[object, object]:
    """(SkeletonPose, SceneUpdate) of one frame's estimate: positions (21, 3) world metres, rotations
    (21, 4) wxyz or None, bone offsets (21, 3) metres."""
    pose = _frame_pose(positions, rotations, bone_offsets)
    skeleton = messages.pose_message(pose, frame_index, timestamp_ns)
    if rotations is None:
        for joint in skeleton.joints:
            joint.ClearField("local_rotation")
    scene = messages.skeleton_scene(pose, timestamp_ns)
    for entity in scene.entities:
        entity.id = ESTIMATE_ENTITY
        for sphere in entity.spheres:
            sphere.color.CopyFrom(JOINT_COLOUR)
        for line in entity.lines:
            line.color.CopyFrom(BONE_COLOUR)
    return skeleton, scene


class EstimateWriter:
    """Writes estimates to ``path`` frame by frame (module docstring); a context manager.

    Args:
        path: the ``.mcap`` file to create.
        cameras: the capture's cameras, when images are copied (their calibration goes in once).
        chunk_size: target uncompressed chunk size, bytes (small: a reader following the file sees frames sooner).
    """

    def __init__(self, path: str | Path, *, cameras: Sequence[Camera] | None = None, chunk_size: int = 1 << 20) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.cameras = list(cameras) if cameras is not None else None
        self._file = open(self.path, "wb")
        self._writer = ProtobufWriter(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._calibrated = False
        self.frames = 0

    def write(
        self,
        frame_index: int,
        timestamp_ns: int,
        positions: np.ndarray,
        rotations: np.ndarray | None,
        bone_offsets: np.ndarray,
        *,
        images: Sequence[bytes] | None = None,
        truth: fmt.FramePose | None = None,
    ) -> None:
        """One frame: its estimate, and optionally its encoded views and ground truth."""
        timestamp_ns = int(timestamp_ns)
        skeleton, scene = estimate_messages(frame_index, timestamp_ns, positions, rotations, bone_offsets)
        self._write(ESTIMATE_TOPIC, skeleton, timestamp_ns)
        self._write(ESTIMATE_SCENE_TOPIC, scene, timestamp_ns)
        if images is not None:
            self._write_images(images, timestamp_ns)
        if truth is not None:
            self.write_truth(frame_index, timestamp_ns, truth)
        self.frames += 1

    def write_truth(self, frame_index: int, timestamp_ns: int, truth: fmt.FramePose) -> None:
        """A frame's ground truth, on the capture's own topics (``/mocap/skeleton``, ``/mocap/skeleton_scene``)."""
        timestamp_ns = int(timestamp_ns)
        self._write(fmt.SKELETON_TOPIC, messages.pose_message(truth, frame_index, timestamp_ns), timestamp_ns)
        self._write(fmt.SKELETON_SCENE_TOPIC, messages.skeleton_scene(truth, timestamp_ns), timestamp_ns)

    def _write_images(self, images: Sequence[bytes], timestamp_ns: int) -> None:
        if self.cameras is None or len(images) != len(self.cameras):
            raise ValueError(f"{self.path}: images need the capture's cameras, one image per camera")
        if not self._calibrated:
            for c, camera in enumerate(self.cameras):
                self._write(fmt.calibration_topic(c), messages.calibration_message(camera, c, timestamp_ns), timestamp_ns)
                self._write(fmt.TF_TOPIC, messages.transform_message(camera, c, timestamp_ns), timestamp_ns)
            self._calibrated = True
        for c, data in enumerate(images):
            message = CompressedImage(
                timestamp=messages.timestamp(timestamp_ns),
                frame_id=fmt.camera_frame_id(c),
                data=bytes(data),
                format=read_header(data).format,
            )
            self._write(fmt.image_topic(c), message, timestamp_ns)

    def _write(self, topic: str, message: object, timestamp_ns: int) -> None:
        self._writer.write_message(topic, message, log_time=timestamp_ns, publish_time=timestamp_ns)

    def close(self) -> None:
        if self._file.closed:
            return
        self._writer.finish()
        self._file.close()

    def __enter__(self) -> EstimateWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


def write_bvh(path: str | Path, rotations: np.ndarray | None, positions: np.ndarray, bone_offsets: np.ndarray, frame_rate: float) -> Path:
    """A BVH of the estimates: rotations (F, 21, 4) wxyz, positions (F, 21, 3) world metres (the root
    follows joint 0), bone offsets (21, 3) metres, frame rate in Hz."""
    from mvvbench.skeleton.bvh_writer import save_bvh
    from mvvbench.skeleton.joints import Skeleton
    from mvvbench.skeleton.motion import MotionClip

    if rotations is None:
        raise ValueError(
            f"{path}: this model (a regression) estimates joint positions only and a BVH needs joint rotations;"
            " use a model of an embedding or floor method, or write the MCAP only"
        )
    rotations = np.asarray(rotations, dtype=np.float64)
    rotations = rotations / np.linalg.norm(rotations, axis=-1, keepdims=True)
    clip = MotionClip(
        Skeleton(np.asarray(bone_offsets, dtype=np.float64)), rotations, np.asarray(positions, dtype=np.float64)[:, 0], float(frame_rate)
    )
    return save_bvh(path, clip)
