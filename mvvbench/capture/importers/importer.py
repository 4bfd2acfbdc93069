"""Import real footage into the capture format: views + calibration + optional BVH -> one MCAP file."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

import mvvbench
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.format import CaptureMetadata, FrameLabel
from mvvbench.capture.importers.calibration import load_calibration
from mvvbench.capture.importers.frame_size import SizeFit, camera_for_view
from mvvbench.capture.importers.ground_truth import clip_positions, poses_at
from mvvbench.capture.importers.views import ViewSource
from mvvbench.capture.writer import CaptureWriter
from mvvbench.skeleton.joints import Skeleton


@dataclass
class GroundTruthSource:
    """A BVH file and how its clock relates to the video's: ``conf/import.yaml``'s ``bvh`` section,
    which holds every default (``cli.spec_from_config`` builds it)."""

    path: Path
    joint_map: str | None
    scale: float | None
    time_offset_s: float
    outside: str


@dataclass
class ImportSpec:
    """Everything ``import_capture`` needs; fields as in ``conf/import.yaml``, which holds every
    default (``cli.spec_from_config`` builds one from the composed config)."""

    output: Path
    views: list[Path]
    calibration: Path
    calibration_format: str
    qualisys_subpixels: float
    frame_rate: float | None
    start_frame: int
    max_frames: int | None
    image_format: str
    jpeg_quality: int
    ground_truth: GroundTruthSource | None
    dataset: str
    sequence: str | None
    performer: str
    volume_min: tuple[float, float, float]
    volume_max: tuple[float, float, float]
    extra: dict[str, str]
    progress: bool
    size_fit: SizeFit


def _frame_rate(spec: ImportSpec, sources: list[ViewSource]) -> float:
    if spec.frame_rate is not None:
        return float(spec.frame_rate)
    rates = {round(s.frame_rate, 6) for s in sources if s.frame_rate is not None}
    if len(rates) > 1:
        raise CaptureError(f"the videos run at different rates {sorted(rates)} Hz; set frame_rate", path=sources[0].path)
    if not rates or len(rates) == 1 and any(s.frame_rate is None for s in sources):
        raise CaptureError("image folders carry no frame rate; set frame_rate", path=sources[0].path)
    return rates.pop()


def _frame_count(spec: ImportSpec, sources: list[ViewSource]) -> int:
    available = [s.frame_count - spec.start_frame for s in sources]
    if spec.max_frames is None and len(set(available)) > 1:
        counts = ", ".join(f"{s.path.name}: {s.frame_count}" for s in sources)
        raise CaptureError(f"the views have different lengths ({counts}); set max_frames", path=sources[0].path)
    count = min(available) if spec.max_frames is None else min(spec.max_frames, *available)
    if count <= 0:
        raise CaptureError(f"no frames to import from start_frame {spec.start_frame}", path=sources[0].path)
    return count


def import_capture(spec: ImportSpec) -> Path:
    """Write ``spec.output``; returns its path. Frame k is at ``k / frame_rate`` seconds."""
    cameras = load_calibration(spec.calibration, calibration_format=spec.calibration_format, subpixels=spec.qualisys_subpixels)
    if len(spec.views) != len(cameras):
        raise CaptureError(f"{len(spec.views)} views for {len(cameras)} calibrated cameras", path=spec.calibration)
    sources = [ViewSource.open(p) for p in spec.views]
    cameras = [camera_for_view(c, s.frame_size, spec.size_fit, path=s.path) for c, s in zip(cameras, sources, strict=True)]
    frame_rate = _frame_rate(spec, sources)
    count = _frame_count(spec, sources)
    times_s = np.arange(count) / frame_rate
    keep = np.ones(count, dtype=bool)
    poses = None
    if spec.ground_truth is not None:
        poses, keep = _ground_truth(spec.ground_truth, times_s)
    sequence = spec.sequence or Path(spec.output).stem
    metadata = CaptureMetadata(
        dataset=spec.dataset,
        generator="mvvbench.import",
        generator_version=mvvbench.__version__,
        seed=None,
        volume_min=spec.volume_min,
        volume_max=spec.volume_max,
        frame_rate=frame_rate,
        camera_count=len(cameras),
        sequence=sequence,
        extra={**spec.extra, "source_views": ";".join(map(str, spec.views)), "source_calibration": str(spec.calibration)},
    )
    skeleton = _single_skeleton(poses) if poses is not None else None
    label = FrameLabel(pose_class=-1, pose_name="", performer=spec.performer, sequence=sequence)
    streams = [s.frames(spec.start_frame, count, c, spec.size_fit) for s, c in zip(sources, cameras, strict=True)]
    with CaptureWriter(
        spec.output,
        metadata=metadata,
        cameras=cameras,
        skeleton=skeleton,
        image_format=spec.image_format,
        jpeg_quality=spec.jpeg_quality,
    ) as writer:
        for k in tqdm(range(count), desc=f"import {sequence}", unit="frame", disable=not spec.progress):
            images = [next(stream) for stream in streams]
            if keep[k]:
                pose = poses[k] if poses is not None else None
                writer.write_frame(round(times_s[k] * 1e9), images, pose=pose, label=label)
    return Path(spec.output)


def _ground_truth(source: GroundTruthSource, times_s: np.ndarray) -> tuple[list, np.ndarray]:
    """Poses at the video frame times (None where dropped) and which frames to keep."""
    from mvvbench.skeleton.bvh_file import BvhError
    from mvvbench.skeleton.bvh_reader import load_bvh

    try:
        clip = load_bvh(source.path, joint_map=source.joint_map, scale=source.scale)
    except BvhError as error:  # named once: "gt.bvh: line 3: ...", not "gt.bvh: gt.bvh, line 3: ..."
        message = str(error)
        for separator in (": ", ", "):
            message = message.removeprefix(f"{source.path}{separator}")
        raise CaptureError(message, path=source.path) from None
    clip_times = times_s + source.time_offset_s
    inside = ~np.isnan(clip_positions(clip, clip_times))
    if not inside.all():
        span = f"0 .. {(clip.frame_count - 1) / clip.frame_rate:.3f} s"
        message = f"{np.count_nonzero(~inside)} video frames fall outside the BVH's time span {span} (time_offset_s {source.time_offset_s})"
        if source.outside != "drop":
            raise CaptureError(f"{message}; set bvh.outside=drop to leave them out", path=source.path)
        warnings.warn(f"{source.path}: {message}: dropped", stacklevel=3)
    poses: list = [None] * len(times_s)
    for k, pose in zip(np.flatnonzero(inside), poses_at(clip, clip_times[inside]), strict=True):
        poses[k] = pose
    return poses, inside


def _single_skeleton(poses: list) -> Skeleton:
    """One BVH file is one performer: the skeleton of its first pose stands for the file."""
    return Skeleton(next(p for p in poses if p is not None).bone_offsets)
