"""The capture format's vocabulary: topic names, record names, and the per-file and per-frame data.

One MCAP file holds one captured sequence (``datasets/README.md`` documents every topic).
Frame i is the set of messages, on every topic, whose ``log_time`` equals ``timestamps_ns[i]``
(nanoseconds since the capture start). Quaternions here are wxyz (scalar first); the MCAP
messages carry xyzw (Foxglove's order), converted only in the writer and the reader.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from mvvbench.skeleton.joints import NUM_JOINTS, Skeleton

FORMAT_VERSION = "1"
WORLD_FRAME = "world"
TF_TOPIC = "/tf"
SKELETON_TOPIC = "/mocap/skeleton"
SKELETON_SCENE_TOPIC = "/mocap/skeleton_scene"
LABELS_TOPIC = "/labels"
METADATA_RECORD = "mvvbench"
SKELETON_RECORD = "mvvbench.skeleton"
TIMESTAMPS_ATTACHMENT = "mvvbench.timestamps_ns"
TIMESTAMPS_MEDIA_TYPE = "application/x-int64-le"

SCHEMA_COMPRESSED_IMAGE = "foxglove.CompressedImage"
SCHEMA_CAMERA_CALIBRATION = "foxglove.CameraCalibration"
SCHEMA_FRAME_TRANSFORM = "foxglove.FrameTransform"
SCHEMA_SCENE_UPDATE = "foxglove.SceneUpdate"
SCHEMA_SKELETON_POSE = "mvvbench.SkeletonPose"
SCHEMA_FRAME_LABEL = "mvvbench.FrameLabel"


def camera_frame_id(index: int) -> str:
    """The name of camera ``index``: its ``frame_id`` and the middle of its topics (``cam3``)."""
    return f"cam{index}"


def image_topic(index: int) -> str:
    return f"/{camera_frame_id(index)}/image"


def calibration_topic(index: int) -> str:
    return f"/{camera_frame_id(index)}/calibration"


def expected_schema(topic: str) -> str | None:
    """The schema name a topic of the format must carry; None for a topic outside the format."""
    fixed = {
        TF_TOPIC: SCHEMA_FRAME_TRANSFORM,
        SKELETON_TOPIC: SCHEMA_SKELETON_POSE,
        SKELETON_SCENE_TOPIC: SCHEMA_SCENE_UPDATE,
        LABELS_TOPIC: SCHEMA_FRAME_LABEL,
    }
    if topic in fixed:
        return fixed[topic]
    index = camera_index(topic)
    if index is None:
        return None
    return SCHEMA_COMPRESSED_IMAGE if topic.endswith("/image") else SCHEMA_CAMERA_CALIBRATION


def camera_index(topic: str) -> int | None:
    """``/cam3/image`` or ``/cam3/calibration`` -> 3; anything else -> None."""
    parts = topic.split("/")
    if len(parts) != 3 or parts[0] != "" or parts[2] not in ("image", "calibration"):
        return None
    name = parts[1]
    if not name.startswith("cam") or not name[3:].isdigit() or str(int(name[3:])) != name[3:]:
        return None
    return int(name[3:])


_RESERVED_METADATA_KEYS = (
    "format_version",
    "dataset",
    "generator",
    "generator_version",
    "seed",
    "volume_min",
    "volume_max",
    "frame_rate",
    "camera_count",
    "sequence",
)


@dataclass(frozen=True, eq=False)
class CaptureMetadata:
    """What a capture is, stored in the MCAP metadata record ``mvvbench``.

    Attributes:
        dataset: e.g. ``"rom"``, ``"ballet"``, or the name of an imported recording.
        generator: the program that wrote the file, e.g. ``"mvvbench.studio"``, ``"mvvbench.import"``.
        generator_version: its version string.
        seed: the random seed of a synthetic capture; None for a real one.
        volume_min, volume_max: (3,) float64 corners of the axis-aligned capture volume, world metres.
        frame_rate: frames per second, Hz.
        camera_count: number of cameras C (topics ``/cam0`` .. ``/cam{C-1}``).
        sequence: the sequence this file holds, e.g. ``"ballet_2"``.
        extra: free-form string pairs (their keys may not reuse the names above).
    """

    dataset: str
    generator: str
    generator_version: str
    seed: int | None
    volume_min: np.ndarray
    volume_max: np.ndarray
    frame_rate: float
    camera_count: int
    sequence: str
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        vmin = np.asarray(self.volume_min, dtype=np.float64).reshape(-1)
        vmax = np.asarray(self.volume_max, dtype=np.float64).reshape(-1)
        if vmin.shape != (3,) or vmax.shape != (3,):
            raise ValueError(f"volume bounds must be (3,) metres, got {vmin.shape} and {vmax.shape}")
        if not np.all(vmin < vmax):
            raise ValueError(f"volume_min {vmin.tolist()} must lie below volume_max {vmax.tolist()} on every axis")
        if not (math.isfinite(self.frame_rate) and self.frame_rate > 0):
            raise ValueError(f"frame_rate must be a positive number of Hz, got {self.frame_rate}")
        if self.camera_count < 1:
            raise ValueError(f"camera_count must be at least 1, got {self.camera_count}")
        clashes = sorted(set(self.extra) & set(_RESERVED_METADATA_KEYS))
        if clashes:
            raise ValueError(f"metadata extra keys {clashes} clash with the format's own keys")
        if any(not isinstance(v, str) for v in self.extra.values()):
            raise ValueError("metadata extra values must be strings")
        object.__setattr__(self, "volume_min", vmin)
        object.__setattr__(self, "volume_max", vmax)
        object.__setattr__(self, "frame_rate", float(self.frame_rate))
        object.__setattr__(self, "camera_count", int(self.camera_count))
        object.__setattr__(self, "extra", dict(self.extra))

    def to_record(self) -> dict[str, str]:
        """The MCAP metadata record's string pairs."""
        return {
            "format_version": FORMAT_VERSION,
            "dataset": self.dataset,
            "generator": self.generator,
            "generator_version": self.generator_version,
            "seed": "" if self.seed is None else str(int(self.seed)),
            "volume_min": json.dumps(self.volume_min.tolist()),
            "volume_max": json.dumps(self.volume_max.tolist()),
            "frame_rate": repr(self.frame_rate),
            "camera_count": str(self.camera_count),
            "sequence": self.sequence,
            **self.extra,
        }

    @classmethod
    def from_record(cls, record: dict[str, str]) -> CaptureMetadata:
        """Inverse of ``to_record``; raises KeyError or ValueError on a malformed record."""
        missing = [k for k in _RESERVED_METADATA_KEYS if k not in record]
        if missing:
            raise KeyError(f"metadata record lacks {missing}")
        if record["format_version"] != FORMAT_VERSION:
            raise ValueError(f"format_version {record['format_version']!r}, this reader knows {FORMAT_VERSION!r}")
        return cls(
            dataset=record["dataset"],
            generator=record["generator"],
            generator_version=record["generator_version"],
            seed=int(record["seed"]) if record["seed"] else None,
            volume_min=np.asarray(json.loads(record["volume_min"]), dtype=np.float64),
            volume_max=np.asarray(json.loads(record["volume_max"]), dtype=np.float64),
            frame_rate=float(record["frame_rate"]),
            camera_count=int(record["camera_count"]),
            sequence=record["sequence"],
            extra={k: v for k, v in record.items() if k not in _RESERVED_METADATA_KEYS},
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CaptureMetadata) and self.to_record() == other.to_record()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.to_record().items())))


@dataclass(frozen=True, eq=False)
class FramePose:
    """Ground truth of one frame (one performer).

    Attributes:
        local_rotations: (21, 4) float64 unit quaternions, wxyz, each joint relative to its parent.
        positions: (21, 3) float64 global joint positions, world frame, metres.
        root_position: (3,) float64 world position of the hips, metres.
        bone_offsets: (21, 3) float64 the performer's rest-pose offsets from each joint's parent,
            parent frame, metres (``Skeleton.offsets``).
    """

    local_rotations: np.ndarray
    positions: np.ndarray
    root_position: np.ndarray
    bone_offsets: np.ndarray

    def __post_init__(self) -> None:
        expected = {
            "local_rotations": (NUM_JOINTS, 4),
            "positions": (NUM_JOINTS, 3),
            "root_position": (3,),
            "bone_offsets": (NUM_JOINTS, 3),
        }
        for name, shape in expected.items():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise ValueError(f"FramePose.{name}: expected shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"FramePose.{name} holds non-finite values")
            object.__setattr__(self, name, value)
        norms = np.linalg.norm(self.local_rotations, axis=1)
        if not np.allclose(norms, 1.0, atol=1e-6):
            raise ValueError(f"FramePose.local_rotations must be unit quaternions, norms {norms.round(6).tolist()}")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FramePose) and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in ("local_rotations", "positions", "root_position", "bone_offsets")
        )


@dataclass(frozen=True)
class FrameLabel:
    """Per-frame annotation: the pose class (-1 = none), its name, the performer and the sequence."""

    pose_class: int = -1
    pose_name: str = ""
    performer: str = ""
    sequence: str = ""


def skeleton_to_record(skeleton: Skeleton) -> dict[str, str]:
    """The MCAP metadata record ``mvvbench.skeleton``: names, parents, offsets (J, 3) metres, as JSON."""
    return {
        "names": json.dumps(list(skeleton.names)),
        "parents": json.dumps(list(skeleton.parents)),
        "offsets": json.dumps(skeleton.offsets.tolist()),
    }


def skeleton_from_record(record: dict[str, str]) -> Skeleton:
    """Inverse of ``skeleton_to_record``; raises KeyError or ValueError on a malformed record."""
    return Skeleton(
        np.asarray(json.loads(record["offsets"]), dtype=np.float64),
        names=tuple(json.loads(record["names"])),
        parents=tuple(int(p) for p in json.loads(record["parents"])),
    )
