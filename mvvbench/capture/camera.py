"""Pinhole camera with OpenCV lens distortion.

Extrinsics are world-to-camera, ``x_cam = R @ x_world + t``, metres; camera axes
are OpenCV's (x right, y down, z forward). Projection agrees with
``cv2.projectPoints`` for the same ``K`` and distortion coefficients (its model is written out
here for up to 12 coefficients; the 14-coefficient tilted model calls OpenCV).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class Camera:
    """A calibrated, static camera.

    Attributes:
        name: identifier, e.g. ``"cam0"``.
        K: (3, 3) float64 intrinsic matrix, pixels.
        dist: (n,) float64 OpenCV distortion coefficients ``k1, k2, p1, p2[, k3...]``.
        R: (3, 3) float64 world-to-camera rotation.
        t: (3,) float64 world-to-camera translation, metres.
        width, height: image size in pixels.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int
    _rvec: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        R = np.asarray(self.R, dtype=np.float64)
        t = np.asarray(self.t, dtype=np.float64).reshape(3)
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if K.shape != (3, 3):
            raise ValueError(f"camera {self.name}: expected K of shape (3, 3), got {K.shape}")
        if R.shape != (3, 3):
            raise ValueError(f"camera {self.name}: expected R of shape (3, 3), got {R.shape}")
        if dist.size not in (0, 4, 5, 8, 12, 14):
            raise ValueError(f"camera {self.name}: OpenCV takes 4, 5, 8, 12 or 14 distortion coefficients, got {dist.size}")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError(f"camera {self.name}: R is not a rotation matrix")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera {self.name}: image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "dist", dist if dist.size else np.zeros(5))
        object.__setattr__(self, "_rvec", cv2.Rodrigues(R)[0])

    @classmethod
    def look_at(
        cls,
        name: str,
        eye: np.ndarray,
        target: np.ndarray,
        *,
        focal_px: float,
        width: int,
        height: int,
        dist: np.ndarray | None = None,
        up: np.ndarray = np.array([0.0, 0.0, 1.0]),
    ) -> Camera:
        """A camera at ``eye`` (3,) metres looking at ``target`` (3,) metres, world +Z up in the image."""
        eye = np.asarray(eye, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, up)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        K = np.array([[focal_px, 0.0, (width - 1) / 2], [0.0, focal_px, (height - 1) / 2], [0.0, 0.0, 1.0]])
        return cls(name, K, np.zeros(5) if dist is None else dist, R, -R @ eye, width, height)

    @property
    def centre(self) -> np.ndarray:
        """(3,) centre of projection in world coordinates, metres."""
        return -self.R.T @ self.t

    @property
    def is_distorted(self) -> bool:
        return bool(np.any(self.dist != 0))

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points, metres -> (N, 3) camera-frame points, metres."""
        return np.asarray(points_world, dtype=np.float64) @ self.R.T + self.t

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points, metres -> (N, 2) float64 pixel coordinates (x, y), distortion applied.

        Points behind the camera get NaN, since ``cv2.projectPoints`` mirrors them.
        """
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            return np.zeros((0, 2))
        cam = self.to_camera(pts)
        if self.dist.size == 14:  # the tilted-sensor model: OpenCV's own code
            pixels = cv2.projectPoints(pts, self._rvec, self.t, self.K, self.dist)[0].reshape(-1, 2)
        else:
            # OpenCV's model written out: its Python binding also computes a (2N, 15+) Jacobian
            # nobody asked for, which made a projection map's 4.6M points take 4.5 s.
            with np.errstate(divide="ignore", invalid="ignore"):
                x, y = cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2]
            x, y = _distort(x, y, self.dist)
            pixels = np.stack([self.K[0, 0] * x + self.K[0, 2], self.K[1, 1] * y + self.K[1, 2]], axis=1)
        pixels[cam[:, 2] <= 0] = np.nan
        return pixels

    def unproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(N, 2) pixels and (N,) camera-frame depths z, metres -> (N, 3) world points, metres."""
        rays_cam = self.normalised_rays(pixels)
        pts_cam = rays_cam * np.asarray(depth, dtype=np.float64).reshape(-1, 1)
        return (pts_cam - self.t) @ self.R

    def normalised_rays(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 3) camera-frame rays (x, y, 1) with distortion removed."""
        pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
        undist = cv2.undistortPoints(pix, self.K, self.dist, R=None, P=None, criteria=criteria).reshape(-1, 2)
        return np.concatenate([undist, np.ones((len(undist), 1))], axis=1)

    def rays_world(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 3) unit ray directions in the world frame."""
        rays = self.normalised_rays(pixels) @ self.R
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def _distort(x: np.ndarray, y: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates through OpenCV's distortion model (4, 5, 8 or 12 coefficients:
    k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4]]]), as ``cv2.projectPoints`` applies it."""
    k = np.zeros(12)
    k[: dist.size] = dist
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = k
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6)
    xy = 2 * x * y
    xd = x * radial + p1 * xy + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2 * y * y) + p2 * xy + s3 * r2 + s4 * r4
    return xd, yd
