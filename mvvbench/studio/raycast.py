"""Ray casting against capsules and ellipsoids, with a depth buffer for correct occlusion.

Every camera's per-pixel world rays are computed once (``Camera.rays_world``, so lens
distortion is honoured); each primitive is intersected only with the pixels inside its
projected bounding box. World frame, metres; pixel rays are unit vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvvbench.capture.camera import Camera

_BBOX_MARGIN_PX = 2


@dataclass(frozen=True)
class Primitives:
    """A body as solids, each with a BGR albedo in [0, 1].

    Attributes:
        capsule_a, capsule_b: (Nc, 3) segment end points, world metres.
        capsule_radius: (Nc,) metres.
        capsule_colour: (Nc, 3) BGR albedo.
        ellipsoid_centre: (Ne, 3) world metres.
        ellipsoid_axes: (Ne, 3, 3) rotation whose columns are the ellipsoid's axes (world).
        ellipsoid_radii: (Ne, 3) semi-axes along those columns, metres.
        ellipsoid_colour: (Ne, 3) BGR albedo.
    """

    capsule_a: np.ndarray
    capsule_b: np.ndarray
    capsule_radius: np.ndarray
    capsule_colour: np.ndarray
    ellipsoid_centre: np.ndarray
    ellipsoid_axes: np.ndarray
    ellipsoid_radii: np.ndarray
    ellipsoid_colour: np.ndarray

    @property
    def count(self) -> int:
        return len(self.capsule_radius) + len(self.ellipsoid_radii)

    def bounding_boxes(self) -> np.ndarray:
        """(N, 2, 3) axis-aligned world boxes (min, max), capsules first, then ellipsoids."""
        r = self.capsule_radius[:, None]
        caps = np.stack([np.minimum(self.capsule_a, self.capsule_b) - r, np.maximum(self.capsule_a, self.capsule_b) + r], 1)
        # half-extent of a rotated ellipsoid along world axis i: norm of row i of (axes * radii)
        half = np.linalg.norm(self.ellipsoid_axes * self.ellipsoid_radii[:, None, :], axis=2)
        ells = np.stack([self.ellipsoid_centre - half, self.ellipsoid_centre + half], 1)
        return np.concatenate([caps, ells]).reshape(-1, 2, 3)


@dataclass(frozen=True)
class ViewRays:
    """A camera's pixel rays: ``origin`` (3,) and ``directions`` (H, W, 3) float64 unit vectors."""

    camera: Camera
    origin: np.ndarray
    directions: np.ndarray

    @classmethod
    def of(cls, camera: Camera) -> ViewRays:
        u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64))
        pixels = np.stack([u.ravel(), v.ravel()], axis=1)
        directions = camera.rays_world(pixels).reshape(camera.height, camera.width, 3)
        return cls(camera, camera.centre, directions)


@dataclass
class Hits:
    """Nearest hits of one view: ``depth`` (H, W) metres along the ray (inf = none); for the hit
    pixels, in row-major order, ``pixels`` (N,) flat indices, ``normal`` (N, 3) world unit normals
    and ``albedo`` (N, 3) BGR in [0, 1]."""

    depth: np.ndarray
    pixels: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool silhouette."""
        return np.isfinite(self.depth)


def _pixel_boxes(rays: ViewRays, boxes: np.ndarray) -> np.ndarray:
    """(N, 4) int pixel windows (row0, row1, col0, col1), empty where a box is out of view."""
    cam = rays.camera
    corners = boxes[:, [[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, 1, 1], [1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]], [0, 1, 2]]
    pix = cam.project(corners.reshape(-1, 3)).reshape(len(boxes), 8, 2)
    windows = np.zeros((len(boxes), 4), dtype=int)
    for i in range(len(boxes)):
        if np.any(np.isnan(pix[i])):  # a corner behind the camera: test every pixel
            windows[i] = (0, cam.height, 0, cam.width)
            continue
        lo = np.floor(pix[i].min(0)).astype(int) - _BBOX_MARGIN_PX
        hi = np.ceil(pix[i].max(0)).astype(int) + _BBOX_MARGIN_PX + 1
        windows[i] = (max(lo[1], 0), min(hi[1], cam.height), max(lo[0], 0), min(hi[0], cam.width))
    return windows


def _capsule_depth(origin: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Ray parameter of the first hit with a capsule (inf = miss) for rays ``d`` (..., 3) from ``origin``."""
    ba, oa = b - a, origin - a
    baba, baoa, oaoa = ba @ ba, ba @ oa, oa @ oa
    bard, rdoa = d @ ba, d @ oa
    A = baba - bard * bard
    B = baba * rdoa - baoa * bard
    C = baba * oaoa - baoa * baoa - r * r * baba
    h = B * B - A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-B - np.sqrt(h)) / A
        y = baoa + t_side * bard
        side = (h >= 0) & (A > 1e-12) & (y > 0) & (y < baba)
        depth = np.where(side, t_side, np.inf)
        # end caps: spheres at a (y <= 0) and b (y >= baba)
        for centre in (a, b):
            oc = origin - centre
            bc = d @ oc
            hc = bc * bc - (oc @ oc - r * r)
            t_cap = -bc - np.sqrt(hc)
            depth = np.where((hc >= 0) & (t_cap > 0) & (t_cap < depth), t_cap, depth)
    return np.where(depth > 0, depth, np.inf)


def _ellipsoid_depth(origin: np.ndarray, d: np.ndarray, centre: np.ndarray, axes: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Ray parameter of the first hit with an ellipsoid (inf = miss)."""
    to_unit = axes.T / radii[:, None]  # world -> unit-sphere coordinates
    o = to_unit @ (origin - centre)
    du = d @ to_unit.T
    a = np.einsum("...i,...i->...", du, du)
    b = du @ o
    h = b * b - a * (o @ o - 1.0)
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(h)) / a
    return np.where((h >= 0) & (t > 0), t, np.inf)


def cast(rays: ViewRays, body: Primitives) -> Hits:
    """Nearest hits of every pixel ray with the body's primitives (correct occlusion)."""
    H, W = rays.directions.shape[:2]
    depth = np.full((H, W), np.inf)
    owner = np.full((H, W), -1, dtype=int)
    windows = _pixel_boxes(rays, body.bounding_boxes())
    n_caps = len(body.capsule_radius)
    for i, (r0, r1, c0, c1) in enumerate(windows):
        if r0 >= r1 or c0 >= c1:
            continue
        d = rays.directions[r0:r1, c0:c1]
        if i < n_caps:
            t = _capsule_depth(rays.origin, d, body.capsule_a[i], body.capsule_b[i], body.capsule_radius[i])
        else:
            e = i - n_caps
            t = _ellipsoid_depth(rays.origin, d, body.ellipsoid_centre[e], body.ellipsoid_axes[e], body.ellipsoid_radii[e])
        block, block_owner = depth[r0:r1, c0:c1], owner[r0:r1, c0:c1]
        nearer = t < block
        block[nearer] = t[nearer]
        block_owner[nearer] = i
    pixels = np.flatnonzero(owner >= 0)
    ids = owner.reshape(-1)[pixels]
    points = rays.origin + rays.directions.reshape(-1, 3)[pixels] * depth.reshape(-1)[pixels, None]
    normal = _normals(body, ids, points)
    albedo = np.concatenate([body.capsule_colour, body.ellipsoid_colour])[ids]
    return Hits(depth, pixels, normal, albedo)


def _normals(body: Primitives, ids: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) outward unit normals at ``points`` (N, 3) on primitives ``ids`` (N,)."""
    n_caps = len(body.capsule_radius)
    normals = np.zeros_like(points)
    caps = ids < n_caps
    if np.any(caps):
        k = ids[caps]
        a, ba = body.capsule_a[k], body.capsule_b[k] - body.capsule_a[k]
        s = np.clip(np.einsum("ij,ij->i", points[caps] - a, ba) / np.maximum(np.einsum("ij,ij->i", ba, ba), 1e-12), 0, 1)
        normals[caps] = points[caps] - (a + s[:, None] * ba)
    ells = ~caps
    if np.any(ells):
        e = ids[ells] - n_caps
        axes, radii = body.ellipsoid_axes[e], body.ellipsoid_radii[e]
        local = np.einsum("nji,nj->ni", axes, points[ells] - body.ellipsoid_centre[e]) / radii**2
        normals[ells] = np.einsum("nij,nj->ni", axes, local)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
