"""Export a capture to the layout ``mvvbench import`` reads: per-camera images or videos,
a calibration file and a BVH of the ground truth.

Layout under ``out_dir``: ``cam{i}/000000.png`` ... (the stored JPEG/PNG bytes, unchanged) or
``cam{i}.avi`` (Motion-JPEG at the capture's frame rate), ``calibration.json`` (plain JSON) or
``calibration.yaml`` (OpenCV FileStorage), and ``ground_truth.bvh`` when the capture has poses
of a single performer.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from mvvbench.capture.errors import CaptureError
from mvvbench.capture.images import read_header
from mvvbench.capture.importers.calibration import write_json, write_opencv
from mvvbench.capture.reader import open_capture

_SUFFIX = {"jpeg": ".jpg", "png": ".png"}


def export_capture(
    capture_path: str | Path,
    out_dir: str | Path,
    *,
    calibration_format: str = "json",
    views: str = "images",
    ground_truth: bool = True,
    progress: bool = False,
) -> Path:
    """Write the layout described in the module docstring; returns ``out_dir``.

    Args:
        capture_path: the capture to export.
        out_dir: created if absent.
        calibration_format: ``json`` (plain JSON) or ``opencv`` (FileStorage YAML).
        views: ``images`` (one folder of image files per camera) or ``video`` (one .avi per camera).
        ground_truth: write ``ground_truth.bvh`` when the capture has poses (one performer only).
        progress: show a tqdm bar over frames.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open_capture(capture_path) as capture:
        if calibration_format == "json":
            write_json(out_dir / "calibration.json", capture.cameras)
        elif calibration_format == "opencv":
            write_opencv(out_dir / "calibration.yaml", capture.cameras)
        else:
            raise ValueError(f"calibration_format must be 'json' or 'opencv', got {calibration_format!r}")
        if views not in ("images", "video"):
            raise ValueError(f"views must be 'images' or 'video', got {views!r}")
        writers = []
        if views == "video":
            fourcc = cv2.VideoWriter_fourcc(*"MJPG")
            for c, camera in enumerate(capture.cameras):
                writer = cv2.VideoWriter(str(out_dir / f"cam{c}.avi"), fourcc, capture.metadata.frame_rate, (camera.width, camera.height))
                if not writer.isOpened():
                    raise CaptureError("OpenCV cannot write a Motion-JPEG video here", path=out_dir / f"cam{c}.avi")
                writers.append(writer)
        else:
            for c in range(len(capture.cameras)):
                (out_dir / f"cam{c}").mkdir(exist_ok=True)
        for frame in tqdm(capture, total=capture.frame_count, desc="export", unit="frame", disable=not progress):
            for c, data in enumerate(frame.encoded_images):
                if writers:
                    writers[c].write(frame.images[c])
                else:
                    (out_dir / f"cam{c}" / f"{frame.index:06d}{_SUFFIX[read_header(data).format]}").write_bytes(data)
        for writer in writers:
            writer.release()
        if ground_truth and capture.has_poses:
            _write_ground_truth(capture, out_dir / "ground_truth.bvh")
    return out_dir


def _write_ground_truth(capture, path: Path) -> None:
    from mvvbench.skeleton.bvh_writer import save_bvh
    from mvvbench.skeleton.joints import Skeleton
    from mvvbench.skeleton.motion import MotionClip

    rotations, _, roots, offsets = capture.poses()
    if not np.allclose(offsets, offsets[0], atol=1e-12):
        raise CaptureError("poses of several performers cannot go into one BVH file", path=capture.path, topic="/mocap/skeleton")
    save_bvh(path, MotionClip(Skeleton(offsets[0]), rotations, roots, capture.metadata.frame_rate))
