"""How faithfully a thresholded PVH holds the body: measured against the voxels the body fills.

For one frame, the *kept* voxels are those whose occupancy exceeds the frame's threshold D
(the voxels that carry the performer in eq. 7's ``sigmoid(k (p - D))``); the *body* voxels are
those whose centre lies inside the performer's solids (a synthetic studio knows them). Figures:

- ``iou``: |kept & body| / |kept | body|.
- ``joints_within_voxel``: the share of the 21 ground-truth joints whose voxel, or one of its
  26 neighbours, is kept (the joint lies within one voxel of the hull).
- ``centroid_error_m``: distance from the PVH's weighted centroid (eq. 6) to the centroid of the
  body voxels, metres.
- ``kept_voxels``, ``body_voxels``: the two counts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mvvbench.volume.grid import VoxelGrid

FIGURES = ("iou", "joints_within_voxel", "centroid_error_m", "kept_voxels", "body_voxels")
_NEIGHBOURS = np.stack(np.meshgrid(*([np.arange(-1, 2)] * 3), indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass(frozen=True)
class Fidelity:
    """One frame's PVH against the body (module docstring)."""

    iou: float
    joints_within_voxel: float
    centroid_error_m: float
    kept_voxels: int
    body_voxels: int

    def as_array(self) -> np.ndarray:
        """(5,) float64 in ``FIGURES`` order."""
        return np.array([getattr(self, name) for name in FIGURES], dtype=np.float64)


def body_voxels(grid: VoxelGrid, inside: Callable[[np.ndarray], np.ndarray], box: np.ndarray) -> np.ndarray:
    """Flat indices (int64, sorted) of the voxels whose centre lies inside a body.

    Args:
        grid: the voxel grid.
        inside: (M, 3) world points, metres -> (M,) bool.
        box: (2, 3) world box (min, max) holding the body, metres; only voxels in it are tested.
    """
    lo = np.clip(np.floor((box[0] - grid.volume_min) / grid.voxel_size).astype(int), 0, np.array(grid.shape))
    hi = np.clip(np.ceil((box[1] - grid.volume_min) / grid.voxel_size).astype(int) + 1, 0, np.array(grid.shape))
    if np.any(hi <= lo):
        return np.zeros(0, dtype=np.int64)
    ijk = np.stack(np.meshgrid(*(np.arange(a, b) for a, b in zip(lo, hi)), indexing="ij"), axis=-1).reshape(-1, 3)
    centres = grid.volume_min + (ijk + 0.5) * grid.voxel_size
    ijk = ijk[inside(centres)]
    return np.sort(np.ravel_multi_index(tuple(ijk.T), grid.shape)).astype(np.int64)


def frame_fidelity(grid: VoxelGrid, kept: np.ndarray, body: np.ndarray, joints: np.ndarray, pvh_centroid: np.ndarray) -> Fidelity:
    """Fidelity of one frame.

    Args:
        grid: the capture's voxel grid.
        kept: (K,) int64 flat voxel indices of the PVH above the frame's threshold.
        body: (B,) int64 flat voxel indices inside the body (:func:`body_voxels`).
        joints: (21, 3) ground-truth joint positions, world metres.
        pvh_centroid: (3,) the PVH's weighted centroid, world metres (NaN for an empty hull).
    """
    kept, body = np.unique(kept), np.unique(body)
    both = np.intersect1d(kept, body, assume_unique=True).size
    union = kept.size + body.size - both
    shape = np.array(grid.shape)
    index = np.floor((np.asarray(joints, dtype=np.float64) - grid.volume_min) / grid.voxel_size).astype(np.int64)
    around = index[:, None, :] + _NEIGHBOURS[None]  # (J, 27, 3)
    valid = np.all((around >= 0) & (around < shape), axis=-1)
    flat = np.where(valid, np.ravel_multi_index(tuple(np.clip(around, 0, shape - 1).transpose(2, 0, 1)), grid.shape), -1)
    near = (np.isin(flat, kept) & valid).any(axis=1)
    if body.size and np.all(np.isfinite(pvh_centroid)):
        body_centroid = grid.volume_min + (np.stack(np.unravel_index(body, grid.shape), axis=1).mean(axis=0) + 0.5) * grid.voxel_size
        centroid_error = float(np.linalg.norm(np.asarray(pvh_centroid, dtype=np.float64) - body_centroid))
    else:
        centroid_error = float("nan")
    return Fidelity(both / union if union else 0.0, float(near.mean()), centroid_error, int(kept.size), int(body.size))


def summarise(per_frame: np.ndarray | Sequence[np.ndarray]) -> dict[str, float]:
    """Per-capture figures from (F, 5) per-frame rows (``FIGURES`` order; NaN rows = not measured):
    the mean IoU, joint share and centroid error, the median voxel counts, and the frame count."""
    rows = np.asarray(per_frame, dtype=np.float64).reshape(-1, len(FIGURES))
    rows = rows[np.isfinite(rows[:, 0])]
    if not len(rows):
        return {}
    return {
        "iou": float(rows[:, 0].mean()),
        "joints_within_voxel_pct": 100.0 * float(rows[:, 1].mean()),
        "centroid_error_mm": 1000.0 * float(np.nanmean(rows[:, 2])),
        "kept_voxels_median": float(np.median(rows[:, 3])),
        "body_voxels_median": float(np.median(rows[:, 4])),
        "frames": float(len(rows)),
    }
