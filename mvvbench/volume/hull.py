"""Probabilistic visual hull (eqs. 2-5, read as in docs/method.md) and its weighted centroid (eq. 6).

Each voxel centre samples every camera's soft matte at its static projection
(:class:`~mvvbench.volume.projection.ProjectionMap`); the samples are fused per voxel:

- ``product`` (default): ``p(V) = prod_c p(V|c)``, Grauman et al.'s fusion: high only where
  every view sees foreground.
- ``paper_eq5``: the printed ``prod_c 1 / (1 + exp(p(V|c)))``, kept for fidelity experiments. It
  *decreases* as evidence grows (a voxel every view calls foreground gets ``(1 + e)^-C``, one
  every view calls background ``2^-C``), so it is not an occupancy; docs/method.md explains.

A voxel that projects outside a view (or behind the camera) is outside the capture volume:
``outside="zero"`` gives it occupancy 0; ``outside="ignore"`` leaves that view out of its fusion.

Coarse to fine (``product`` only): a cell's occupancy is at most ``prod_c max`` of the matte over
the pixels its voxels sample, read from a max pyramid. Cells whose bound is below
``min_occupancy`` are not enumerated, and of the voxels of the other cells only those with
``p >= min_occupancy`` are kept. Every voxel left out has ``p < min_occupancy``, so the carved
hull equals the dense one to within ``min_occupancy`` per voxel. Downstream (centroid,
threshold, histogram) those voxels are empty: product fusion leaves a floor on background
voxels (a screen that eq. 1 scores 0.41 fuses to 0.41^9 = 3e-4 over 9 views), and summed over
half a million voxels that floor would pull the centroid towards the volume's centre. ``paper_eq5`` is
largest on empty voxels, so nothing could be carved: it is always computed densely.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mvvbench.volume.grid import VoxelGrid
from mvvbench.volume.projection import BoundPyramid, MatteStack, ProjectionMap

FUSIONS = ("product", "paper_eq5")
OUTSIDE_POLICIES = ("zero", "ignore")


@dataclass(frozen=True)
class Hull:
    """A PVH over the voxels it enumerates; every other voxel of ``grid`` counts as empty
    (its occupancy is below ``min_occupancy`` when carved coarse to fine, else exactly 0).

    Attributes:
        grid: the voxel grid.
        slots: (M,) int64 grid slots of the enumerated voxels (never padding).
        occupancy: (M,) float32 occupancy p(V_i) in [0, 1].
        positions: (M, 3) float32 voxel centres, world metres.
    """

    grid: VoxelGrid
    slots: np.ndarray
    occupancy: np.ndarray
    positions: np.ndarray

    def dense(self) -> np.ndarray:
        """(nx, ny, nz) float32 occupancy over the whole grid."""
        return self.grid.to_dense(self.slots, self.occupancy)


def _sentinel(fusion: str, outside: str) -> float:
    if fusion == "paper_eq5":
        return float("nan")
    return 0.0 if outside == "zero" else 1.0


def fuse(samples: np.ndarray, *, fusion: str, outside: str) -> np.ndarray:
    """(C, M) float32 matte samples (out-of-view samples hold the fusion's sentinel: 0 or 1 for
    ``product``, NaN for ``paper_eq5``) -> (M,) float32 occupancy."""
    if fusion == "product":
        return np.prod(samples, axis=0, dtype=np.float32)
    if fusion == "paper_eq5":
        factors = 1.0 / (1.0 + np.exp(samples, dtype=np.float32))
        hidden = np.isnan(samples)
        factors[hidden] = 1.0
        occupancy = np.prod(factors, axis=0, dtype=np.float32)
        if outside == "zero":
            occupancy[hidden.any(axis=0)] = 0.0
        return occupancy
    raise ValueError(f"fusion must be one of {FUSIONS}, got {fusion!r}")


def probabilistic_visual_hull(
    mattes: MatteStack | Sequence[np.ndarray],
    projection: ProjectionMap,
    *,
    fusion: str = "product",
    outside: str = "zero",
    coarse_to_fine: bool = True,
    min_occupancy: float = 1e-4,
    pyramid: BoundPyramid | None = None,
) -> Hull:
    """Fuse one frame's mattes into a PVH.

    Args:
        mattes: a :class:`MatteStack` from ``projection`` or one (H_c, W_c) float32 matte in
            [0, 1] per camera at the projection map's resolution (1 = foreground).
        projection: the capture's :class:`ProjectionMap`.
        fusion: ``"product"`` or ``"paper_eq5"`` (see the module docstring).
        outside: ``"zero"`` or ``"ignore"``: voxels outside a view.
        coarse_to_fine: carve cells whose occupancy bound is below ``min_occupancy`` (product only).
        min_occupancy: the carving bound; also the per-voxel tolerance against the dense hull.
        pyramid: a reusable :class:`BoundPyramid` buffer (saves an allocation per frame).
    Returns:
        The :class:`Hull`: enumerated slots and their occupancy.
    """
    if fusion not in FUSIONS:
        raise ValueError(f"fusion must be one of {FUSIONS}, got {fusion!r}")
    if outside not in OUTSIDE_POLICIES:
        raise ValueError(f"outside must be one of {OUTSIDE_POLICIES}, got {outside!r}")
    stack = mattes if isinstance(mattes, MatteStack) else projection.pack(mattes)
    sentinel = _sentinel(fusion, outside)
    stack.buffer[-1] = sentinel
    grid = projection.grid
    if coarse_to_fine and fusion == "product":
        pyramid = pyramid or BoundPyramid.empty(projection)
        pyramid.fill(projection, stack, sentinel)
        cells = pyramid.surviving_cells(projection, sentinel, min_occupancy)
        slots = grid.slots_of_cells(cells)
        if grid.has_padding:
            slots = slots[projection.valid_slot[slots]]
        return _carve_voxels(stack.buffer, projection.slot_pixel, slots, grid, min_occupancy)
    slots = np.flatnonzero(projection.valid_slot)
    occupancy = fuse(stack.buffer[projection.slot_pixel[:, slots]], fusion=fusion, outside=outside)
    return Hull(grid, slots, occupancy, grid.slot_centres[slots])


def _carve_voxels(buffer: np.ndarray, slot_pixel: np.ndarray, slots: np.ndarray, grid: VoxelGrid, min_occupancy: float) -> Hull:
    """Product fusion camera by camera over ``slots``, dropping a voxel once its running product
    is below ``min_occupancy`` (later factors are <= 1, so it can only fall further)."""
    occupancy = np.ones(slots.size, dtype=np.float32)
    for camera_pixels in slot_pixel:
        occupancy *= buffer[camera_pixels[slots]]
        keep = occupancy >= min_occupancy
        slots, occupancy = slots[keep], occupancy[keep]
    return Hull(grid, slots, occupancy, grid.slot_centres[slots])


def weighted_centroid(positions: np.ndarray, occupancy: np.ndarray) -> np.ndarray:
    """Eq. 6, normalised: ``sum_i V_i p_i / sum_i p_i``.

    Args:
        positions: (M, 3) voxel centres, world metres.
        occupancy: (M,) occupancy, >= 0.
    Returns:
        (3,) float64 centroid, world metres; NaN when the total occupancy is 0 (an empty frame).
    """
    positions = np.asarray(positions)
    occupancy = np.asarray(occupancy)
    if positions.ndim != 2 or positions.shape[1] != 3 or occupancy.shape != positions.shape[:1]:
        raise ValueError(f"expected positions (M, 3) and occupancy (M,), got {positions.shape} and {occupancy.shape}")
    total = float(occupancy.sum(dtype=np.float64))
    if total <= 0:
        return np.full(3, np.nan)
    return (occupancy.astype(np.float64) @ positions.astype(np.float64)) / total
