"""How faithfully a thresholded PVH holds the body: measured against the voxels the body fills.

For one frame, the *kept* voxels are those whose occupancy exceeds the frame's threshold D
(the voxels that carry the performer in eq. 7's ``sigmoid(k (p - D))``); the *body* voxels are
the voxel centres inside the performer's solids (the studio knows them). Three figures:

- ``iou``: |kept & body| / |kept | body|.
- ``joints_within_voxel``: the share of the 21 ground-truth joints whose voxel, or one of its
  26 neighbours, is kept (the joint is within one voxel of the hull).
- ``centroid_error_m``: distance from the PVH's weighted centroid (eq. 6) to the body voxels'
  centroid, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation

from mvvbench.volume.grid import VoxelGrid

FIGURES = ("iou", "joints_within_voxel", "centroid_error_m", "kept_voxels", "body_voxels")


@dataclass(frozen=True)
class Fidelity:
    """One frame's PVH against the body (module docstring). Counts are voxels."""

    iou: float
    joints_within_voxel: float
    centroid_error_m: float
    kept_voxels: int
    body_voxels: int

    def as_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name in FIGURES}


def voxel_of(grid: VoxelGrid, points: np.ndarray) -> np.ndarray:
    """(M, 3) int64 voxel indices (ix, iy, iz) of (M, 3) world points, metres (may lie outside the grid)."""
    return np.floor((np.asarray(points, dtype=np.float64) - grid.volume_min) / grid.voxel_size).astype(np.int64)


def frame_fidelity(
    grid: VoxelGrid,
    kept: np.ndarray,
    body: np.ndarray,
    joints: np.ndarray,
    pvh_centroid: np.ndarray,
) -> Fidelity:
    """Fidelity of one frame.

    Args:
        grid: the capture's voxel grid.
        kept: (nx, ny, nz) bool, voxels of the PVH above the frame's threshold.
        body: (nx, ny, nz) bool, voxels whose centre lies inside the body.
        joints: (21, 3) ground-truth joint positions, world metres.
        pvh_centroid: (3,) the PVH's weighted centroid, world metres (NaN for an empty hull).
    """
    union = int(np.count_nonzero(kept | body))
    iou = float(np.count_nonzero(kept & body)) / union if union else 0.0
    near = binary_dilation(kept, structure=np.ones((3, 3, 3), bool))
    index = voxel_of(grid, joints)
    inside = np.all((index >= 0) & (index < np.array(grid.shape)), axis=1)
    hit = np.zeros(len(index), dtype=bool)
    hit[inside] = near[tuple(index[inside].T)]
    body_index = np.argwhere(body)
    if len(body_index) and np.all(np.isfinite(pvh_centroid)):
        body_centroid = grid.volume_min + (body_index.mean(axis=0) + 0.5) * grid.voxel_size
        centroid_error = float(np.linalg.norm(np.asarray(pvh_centroid) - body_centroid))
    else:
        centroid_error = float("nan")
    return Fidelity(iou, float(hit.mean()), centroid_error, int(np.count_nonzero(kept)), int(len(body_index)))


def summarise(frames: list[Fidelity]) -> dict[str, float]:
    """Per-capture figures: the mean of each, plus the median kept and body voxel counts
    (``fidelity_<name>``; NaN where no frame was measured)."""
    if not frames:
        return {}
    out = {f"fidelity_{name}": float(np.nanmean([getattr(f, name) for f in frames])) for name in FIGURES[:3]}
    out["fidelity_kept_voxels_median"] = float(np.median([f.kept_voxels for f in frames]))
    out["fidelity_body_voxels_median"] = float(np.median([f.body_voxels for f in frames]))
    out["fidelity_frames"] = float(len(frames))
    return out
