"""The voxel grid over the capture volume, laid out cell by cell for coarse-to-fine carving.

World frame, metres (docs/conventions.md). Voxel ``(ix, iy, iz)`` has its centre at
``volume_min + (i + 0.5) * voxel_size``; its flat index is C-order over ``shape``.

Coarse-to-fine carving works on cubic *cells* of ``cell`` x ``cell`` x ``cell`` voxels. The grid
therefore stores its voxels in *slot* order: cell after cell, and inside a cell in C-order,
so the voxels of any set of cells are found by arithmetic, without a search. When ``shape`` is
not a multiple of ``cell`` the last cells are padded with slots that hold no voxel
(``slot_voxel == -1``); every stage gives those slots occupancy 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class VoxelGrid:
    """An axis-aligned voxel grid.

    Attributes:
        volume_min, volume_max: (3,) float64 corners of the capture volume, world metres.
        voxel_size: edge length of a voxel, metres.
        cell: edge length of a coarse cell, in voxels (1 disables the cell structure).
    Derived:
        shape: (3,) voxels per axis; cell_shape: (3,) cells per axis.
        slot_voxel: (S,) int64 flat voxel index of each slot, -1 for padding, S = n_cells * cell**3.
        slot_centres: (S, 3) float32 voxel centres in world metres (padding slots: NaN).
        has_padding: whether any slot is padding.
    """

    volume_min: np.ndarray
    volume_max: np.ndarray
    voxel_size: float = 0.05
    cell: int = 4
    shape: tuple[int, int, int] = field(init=False)
    cell_shape: tuple[int, int, int] = field(init=False)
    slot_voxel: np.ndarray = field(init=False, repr=False)
    slot_centres: np.ndarray = field(init=False, repr=False)
    has_padding: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lo = np.asarray(self.volume_min, dtype=np.float64).reshape(-1)
        hi = np.asarray(self.volume_max, dtype=np.float64).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,):
            raise ValueError(f"volume bounds must be (3,) vectors, got {lo.shape} and {hi.shape}")
        if not np.all(hi > lo):
            raise ValueError(f"volume_max {hi.tolist()} must exceed volume_min {lo.tolist()} on every axis")
        if not self.voxel_size > 0:
            raise ValueError(f"voxel_size must be positive, got {self.voxel_size}")
        if self.cell < 1:
            raise ValueError(f"cell must be at least 1 voxel, got {self.cell}")
        extent = (hi - lo) / self.voxel_size
        # An extent within 1e-6 of a whole number of voxels is that number (8 m / 5 cm = 160).
        shape = tuple(int(n) for n in np.ceil(extent - 1e-6))
        cell_shape = tuple(-(-n // self.cell) for n in shape)
        object.__setattr__(self, "volume_min", lo)
        object.__setattr__(self, "volume_max", hi)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "cell_shape", cell_shape)
        slot_voxel = self._slot_layout()
        object.__setattr__(self, "slot_voxel", slot_voxel)
        centres = np.full((slot_voxel.size, 3), np.nan, dtype=np.float32)
        valid = slot_voxel >= 0
        centres[valid] = self.voxel_centres(slot_voxel[valid])
        object.__setattr__(self, "slot_centres", centres)
        object.__setattr__(self, "has_padding", bool((slot_voxel < 0).any()))

    def _slot_layout(self) -> np.ndarray:
        b = self.cell
        cx, cy, cz = np.meshgrid(*(np.arange(n) for n in self.cell_shape), indexing="ij")
        lx, ly, lz = np.meshgrid(np.arange(b), np.arange(b), np.arange(b), indexing="ij")
        ix = (cx.reshape(-1, 1) * b + lx.reshape(1, -1)).ravel()
        iy = (cy.reshape(-1, 1) * b + ly.reshape(1, -1)).ravel()
        iz = (cz.reshape(-1, 1) * b + lz.reshape(1, -1)).ravel()
        nx, ny, nz = self.shape
        inside = (ix < nx) & (iy < ny) & (iz < nz)
        flat = (ix * ny + iy) * nz + iz
        return np.where(inside, flat, -1).astype(np.int64)

    @property
    def voxel_count(self) -> int:
        return int(np.prod(self.shape))

    @property
    def cell_count(self) -> int:
        return int(np.prod(self.cell_shape))

    @property
    def slots_per_cell(self) -> int:
        return self.cell**3

    def voxel_centres(self, flat_index: np.ndarray | None = None) -> np.ndarray:
        """(M, 3) float32 centres, world metres, of voxels ``flat_index`` (M,) (all voxels if None)."""
        if flat_index is None:
            flat_index = np.arange(self.voxel_count)
        ijk = np.stack(np.unravel_index(np.asarray(flat_index), self.shape), axis=-1)
        return (self.volume_min + (ijk + 0.5) * self.voxel_size).astype(np.float32)

    def slots_of_cells(self, cells: np.ndarray) -> np.ndarray:
        """(K,) cell indices -> (K * cell**3,) int64 slot indices, cell by cell."""
        per = self.slots_per_cell
        return (np.asarray(cells, dtype=np.int64)[:, None] * per + np.arange(per)).ravel()

    def to_dense(self, slots: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Scatter (M,) ``values`` at (M,) ``slots`` into a (nx, ny, nz) float32 array, 0 elsewhere."""
        dense = np.zeros(self.voxel_count, dtype=np.float32)
        voxel = self.slot_voxel[slots]
        keep = voxel >= 0
        dense[voxel[keep]] = values[keep]
        return dense.reshape(self.shape)
