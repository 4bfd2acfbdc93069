"""Camera rigs: a ring of C cameras about 2.5 m up, looking inward at the capture volume.

Cameras stand on an ellipse (``ring_radius_m``: semi-axes along world x and y; equal for a
circle) around the volume centre, evenly spaced from ``angle_offset_deg``, with a small
seeded jitter of position (real rigs are never perfect). The focal length is either given
in pixels or ``auto``: the largest that keeps all eight corners of the capture volume
inside the image with ``fit_margin`` to spare.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from mvvbench.capture.camera import Camera


def auto_focal_px(eye: np.ndarray, target: np.ndarray, corners: np.ndarray, width: int, height: int, margin: float) -> float:
    """The focal length (pixels) at which ``corners`` (N, 3) world metres just fit the image."""
    probe = Camera.look_at("probe", eye, target, focal_px=1.0, width=width, height=height)
    cam = probe.to_camera(corners)
    if np.any(cam[:, 2] <= 0.1):
        raise ValueError(f"camera at {eye.tolist()} is inside or beside the capture volume: move the ring out")
    half_w, half_h = (width - 1) / 2 * (1 - margin), (height - 1) / 2 * (1 - margin)
    return float(min(half_w / np.max(np.abs(cam[:, 0] / cam[:, 2])), half_h / np.max(np.abs(cam[:, 1] / cam[:, 2]))))


def ring_rig(
    rig: DictConfig, *, width: int, height: int, volume_min: np.ndarray, volume_max: np.ndarray, rng: np.random.Generator
) -> list[Camera]:
    """C cameras on a ring (see the module docstring); ``rig`` is a dataset's ``rig`` config."""
    count = int(rig.cameras)
    if count < 1:
        raise ValueError(f"rig.cameras must be at least 1, got {count}")
    radii = np.broadcast_to(np.asarray(rig.ring_radius_m, dtype=np.float64), (2,))
    target = np.asarray(rig.target, dtype=np.float64)
    corners = np.array(
        [[x, y, z] for x in (volume_min[0], volume_max[0]) for y in (volume_min[1], volume_max[1]) for z in (volume_min[2], volume_max[2])]
    )
    dist = np.asarray(rig.distortion, dtype=np.float64)
    cameras = []
    for i in range(count):
        angle = np.deg2rad(float(rig.angle_offset_deg)) + 2 * np.pi * i / count
        eye = np.array([radii[0] * np.cos(angle), radii[1] * np.sin(angle), float(rig.height_m)])
        eye = eye + rng.normal(0.0, float(rig.jitter_m), 3)
        if rig.focal_px == "auto":
            focal = auto_focal_px(eye, target, corners, width, height, float(rig.fit_margin))
        else:
            focal = float(rig.focal_px) * width / 1920.0
        cameras.append(Camera.look_at(f"cam{i}", eye, target, focal_px=focal, width=width, height=height, dist=dist))
    return cameras
