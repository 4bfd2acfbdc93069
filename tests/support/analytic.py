"""Analytic solids seen by calibrated cameras: the ground truth that verifies the volume stage.

Solids are signed distance functions (SDF, metres, negative inside) in the world frame.
:func:`render_silhouette` sphere-traces every pixel's ray (``Camera.rays_world``, so lens
distortion is honoured exactly) and returns the solid's exact silhouette; :func:`voxelise`
marks the voxels whose centre lies inside. Used by the volume tests and by
``benchmarks/bench_volume.py`` and ``benchmarks/bench_ray_features.py``; nothing here reads a
capture, and the package does not ship it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mvvbench.capture.camera import Camera
from mvvbench.volume.grid import VoxelGrid


def _rotate_z(points: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return (np.asarray(points, dtype=np.float64) - pivot) @ rot.T + pivot


@dataclass(frozen=True)
class Sphere:
    centre: tuple[float, float, float]
    radius: float

    def sdf(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points - np.asarray(self.centre), axis=-1) - self.radius

    def rotated_about_z(self, angle: float, pivot: np.ndarray) -> Sphere:
        return Sphere(tuple(_rotate_z(self.centre, angle, pivot)), self.radius)


@dataclass(frozen=True)
class UprightCylinder:
    """A cylinder with a vertical axis through ``(x, y)``, from ``z0`` to ``z1``."""

    x: float
    y: float
    z0: float
    z1: float
    radius: float

    def sdf(self, points: np.ndarray) -> np.ndarray:
        radial = np.hypot(points[..., 0] - self.x, points[..., 1] - self.y) - self.radius
        axial = np.abs(points[..., 2] - 0.5 * (self.z0 + self.z1)) - 0.5 * (self.z1 - self.z0)
        outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
        return outside + np.minimum(np.maximum(radial, axial), 0.0)

    def rotated_about_z(self, angle: float, pivot: np.ndarray) -> UprightCylinder:
        x, y, _ = _rotate_z([self.x, self.y, 0.0], angle, pivot)
        return UprightCylinder(float(x), float(y), self.z0, self.z1, self.radius)


@dataclass(frozen=True)
class Capsule:
    """All points within ``radius`` of the segment from ``a`` to ``b`` (a limb)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float

    def sdf(self, points: np.ndarray) -> np.ndarray:
        a, b = np.asarray(self.a), np.asarray(self.b)
        ab = b - a
        t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
        return np.linalg.norm(points - a - t[..., None] * ab, axis=-1) - self.radius

    def rotated_about_z(self, angle: float, pivot: np.ndarray) -> Capsule:
        return Capsule(tuple(_rotate_z(self.a, angle, pivot)), tuple(_rotate_z(self.b, angle, pivot)), self.radius)


Solid = Sphere | UprightCylinder | Capsule


@dataclass(frozen=True)
class Union:
    """The union of solids (the minimum of their SDFs)."""

    parts: tuple[Solid, ...]

    def sdf(self, points: np.ndarray) -> np.ndarray:
        return np.min([part.sdf(points) for part in self.parts], axis=0)

    def rotated_about_z(self, angle: float, pivot: np.ndarray) -> Union:
        return Union(tuple(part.rotated_about_z(angle, pivot) for part in self.parts))


def mannequin(root: Sequence[float] = (0.0, 0.0, 0.0), *, heading: float = 0.0) -> Union:
    """A 1.8 m person of capsules standing at ``root`` (floor point, metres), arms out at
    different heights so that no rotation about the vertical maps it onto itself; facing
    ``heading`` radians about +Z."""
    x, y, z = root
    parts = (
        Capsule((x, y, z + 0.95), (x, y, z + 1.45), 0.16),  # torso
        Sphere((x, y, z + 1.65), 0.11),  # head
        Capsule((x + 0.1, y, z + 0.05), (x + 0.1, y, z + 0.9), 0.07),  # legs
        Capsule((x - 0.1, y, z + 0.05), (x - 0.1, y + 0.25, z + 0.9), 0.07),
        Capsule((x, y + 0.18, z + 1.4), (x + 0.05, y + 0.75, z + 1.45), 0.05),  # arm out sideways
        Capsule((x, y - 0.18, z + 1.4), (x + 0.55, y - 0.3, z + 1.0), 0.05),  # arm forward, down
    )
    return Union(parts).rotated_about_z(heading, np.array([x, y, z], dtype=np.float64))


def camera_ring(
    count: int,
    *,
    radius: float,
    target: Sequence[float],
    heights: Sequence[float] = (1.2, 2.6),
    focal_px: float = 200.0,
    width: int = 160,
    height: int = 120,
    dist: np.ndarray | None = None,
    phase: float = 0.0,
) -> list[Camera]:
    """``count`` cameras on a circle of ``radius`` metres about ``target`` (3,), alternating
    between ``heights`` (metres above the floor), all looking at ``target``."""
    target = np.asarray(target, dtype=np.float64)
    cameras = []
    for i in range(count):
        angle = phase + 2 * np.pi * i / count
        eye = target + np.array([radius * np.cos(angle), radius * np.sin(angle), 0.0])
        eye[2] = heights[i % len(heights)]
        cameras.append(Camera.look_at(f"cam{i}", eye, target, focal_px=focal_px, width=width, height=height, dist=dist))
    return cameras


def render_silhouette(
    camera: Camera, solid: Sphere | UprightCylinder | Capsule | Union, *, far: float = 30.0, iterations: int = 128
) -> np.ndarray:
    """(H, W) bool: True where the pixel's ray (through the pixel centre) hits ``solid``."""
    cols, rows = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    pixels = np.stack([cols.ravel(), rows.ravel()], axis=1).astype(np.float64)
    directions = camera.rays_world(pixels)
    origin = camera.centre
    depth = np.zeros(len(pixels))
    hit = np.zeros(len(pixels), dtype=bool)
    active = np.arange(len(pixels))
    for _ in range(iterations):
        if active.size == 0:
            break
        distance = solid.sdf(origin + depth[active, None] * directions[active])
        hit[active[distance < 1e-4]] = True
        depth[active] += distance
        active = active[(distance >= 1e-4) & (depth[active] < far)]
    return hit.reshape(camera.height, camera.width)


def voxelise(solid: Sphere | UprightCylinder | Capsule | Union, grid: VoxelGrid) -> np.ndarray:
    """(nx, ny, nz) bool: voxels of ``grid`` whose centre lies inside ``solid``."""
    return (solid.sdf(grid.voxel_centres().astype(np.float64)) <= 0).reshape(grid.shape)


def render_studio_image(
    camera: Camera,
    solid: Sphere | UprightCylinder | Capsule | Union,
    *,
    performer_bgr: Sequence[int] = (40, 90, 200),
    screen_bgr: Sequence[int] = (200, 40, 30),
) -> np.ndarray:
    """(H, W, 3) uint8 BGR image of ``solid`` in front of a blue screen."""
    mask = render_silhouette(camera, solid)
    return np.where(mask[..., None], np.asarray(performer_bgr, np.uint8), np.asarray(screen_bgr, np.uint8)).astype(np.uint8)
