"""The static voxel -> pixel map of a capture, and the packed per-frame matte buffers it reads.

Cameras do not move, so each voxel centre is projected once per capture (``Camera.project``,
i.e. ``cv2.projectPoints`` with the lens distortion) and stored as a flat pixel index per
camera. Images may be decoded at a reduced resolution ``1 / reduction`` (OpenCV's reduced
JPEG decode): full-resolution pixel ``x`` (pixel centres at integers, docs/conventions.md)
falls in reduced pixel ``floor((x + 0.5) / reduction)``, and a reduced image is
``ceil(W / reduction)`` pixels wide, as ``cv2.IMREAD_REDUCED_*`` returns it.

For coarse-to-fine carving the map also stores, per camera and coarse cell, the pixel bounding
box of the cell's voxel samples, answered per frame by one lookup in a max pyramid
(:class:`BoundPyramid`). The pyramid is built on one *canvas*: every camera's matte, quantised
up to uint8 (``ceil``-like rounding keeps it an upper bound), stacked vertically (each camera's
block an even number of rows, the canvas an even number of columns), so a frame's pyramid is
one ``cv2.dilate`` per level rather than one per camera and level. A box is read at the
smallest level ``k >= 1`` at which it spans at most 2 x 2 blocks of ``2**k`` canvas pixels, from
that level dilated by a 2 x 2 max. Blocks may reach into a neighbouring camera's rows or into
unused canvas columns; that only loosens the bound, which stays an upper bound of the matte
over every pixel any voxel of the cell samples. Level 0 (2 x 2 pixels) is not built: it would
take a full-resolution pass for the few cells that fit it (a cell of 4 voxels spans more pixels
than that), and level 1 bounds them too, only more loosely. A looser bound keeps more cells to
carve, never a different hull: the carve keeps exactly the voxels with ``p >= min_occupancy``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from mvvbench.capture.camera import Camera
from mvvbench.volume.grid import VoxelGrid

REDUCTIONS = (1, 2, 4, 8)
FIRST_LEVEL = 1  # the lowest pyramid level built (module docstring)
_KERNEL_2X2 = np.ones((2, 2), np.uint8)


def reduced_size(width: int, height: int, reduction: int) -> tuple[int, int]:
    """(width, height) of an image decoded at ``1 / reduction``, as OpenCV's reduced decode gives it."""
    return -(-width // reduction), -(-height // reduction)


def choose_reduction(cameras: Sequence[Camera], grid: VoxelGrid, min_pixels_per_voxel: float) -> int:
    """The largest reduction in (1, 2, 4, 8) at which a voxel at the far end of the volume still
    spans ``min_pixels_per_voxel`` pixels in every camera."""
    corners = np.array(np.meshgrid(*zip(grid.volume_min, grid.volume_max), indexing="ij")).reshape(3, -1).T
    footprint = np.inf
    for camera in cameras:
        depth = camera.to_camera(corners)[:, 2]
        far = depth.max()
        if far <= 0:
            continue
        focal = min(camera.K[0, 0], camera.K[1, 1])
        footprint = min(footprint, focal * grid.voxel_size / far)
    return max((r for r in REDUCTIONS if footprint / r >= min_pixels_per_voxel), default=1)


@dataclass
class MatteStack:
    """One frame's mattes packed into one buffer, so fusion gathers every view in one call.

    Attributes:
        buffer: (P + 1,) float32, the flattened mattes of all cameras end to end, then one
            sentinel element that out-of-view samples read (its value is set by the fusion).
        views: per camera a (H_c, W_c) float32 view into ``buffer``; write mattes here.
    """

    buffer: np.ndarray
    views: list[np.ndarray]


@dataclass
class ProjectionMap:
    """Per-capture voxel -> pixel map at one decode reduction. Build with :meth:`build`.

    Attributes:
        grid: the voxel grid.
        image_sizes: per camera (width, height) of the (reduced) mattes it expects.
        reduction: the decode reduction, 1, 2, 4 or 8.
        slot_pixel: (C, S) int32 index of each slot's sample in ``MatteStack.buffer``;
            out of view, behind the camera and padding slots read the sentinel.
        valid_slot: (S,) bool, False for padding slots.
        cell_box_index: (C, n_cells) int32 index of the cell's bound in ``BoundPyramid.levels``,
            -1 when no voxel of the cell is in view of camera c.
        cell_partly_outside: (C, n_cells) bool, some voxel of the cell is outside camera c's view.
        canvas_rows: (C,) first canvas row of each camera (even); canvas_shape: (rows, columns),
            both even.
        level_layout: per pyramid level from ``FIRST_LEVEL`` (offset, width, height) in
            ``BoundPyramid.levels``, up to the highest level any cell reads.
    """

    grid: VoxelGrid
    image_sizes: list[tuple[int, int]]
    reduction: int
    slot_pixel: np.ndarray
    valid_slot: np.ndarray
    cell_box_index: np.ndarray
    cell_partly_outside: np.ndarray
    canvas_rows: np.ndarray
    canvas_shape: tuple[int, int]
    level_layout: list[tuple[int, int, int]] = field(repr=False)
    _bound_index: dict[float, np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, grid: VoxelGrid, cameras: Sequence[Camera], *, reduction: int = 1) -> ProjectionMap:
        """Project every voxel centre of ``grid`` into every camera (distortion applied)."""
        if reduction not in REDUCTIONS:
            raise ValueError(f"reduction must be one of {REDUCTIONS}, got {reduction}")
        if not cameras:
            raise ValueError("a projection map needs at least one camera")
        sizes = [reduced_size(cam.width, cam.height, reduction) for cam in cameras]
        offsets = np.concatenate([[0], np.cumsum([w * h for w, h in sizes])])
        sentinel = int(offsets[-1])
        if sentinel >= np.iinfo(np.int32).max:
            raise ValueError(f"{sentinel} matte pixels overflow int32 indices; use a larger reduction")
        canvas_rows = np.concatenate([[0], np.cumsum([h + h % 2 for _, h in sizes])])
        widest = max(w for w, _ in sizes)
        canvas_shape = (int(canvas_rows[-1]), widest + widest % 2)
        levels = _levels(*canvas_shape[::-1])
        valid = grid.slot_voxel >= 0
        centres = grid.slot_centres[valid].astype(np.float64)
        n_slots, n_cells, per = grid.slot_voxel.size, grid.cell_count, grid.slots_per_cell
        slot_pixel = np.full((len(cameras), n_slots), sentinel, dtype=np.int32)
        level = np.zeros((len(cameras), n_cells), dtype=np.int64)
        box_x = np.zeros((len(cameras), n_cells), dtype=np.int64)
        box_y = np.zeros((len(cameras), n_cells), dtype=np.int64)
        has_view = np.zeros((len(cameras), n_cells), dtype=bool)
        partly_outside = np.zeros((len(cameras), n_cells), dtype=bool)
        for c, (camera, (w, h)) in enumerate(zip(cameras, sizes)):
            pixels = camera.project(centres)
            inside_full = (
                np.isfinite(pixels).all(axis=1)
                & (pixels[:, 0] >= -0.5)
                & (pixels[:, 0] < camera.width - 0.5)
                & (pixels[:, 1] >= -0.5)
                & (pixels[:, 1] < camera.height - 0.5)
            )
            col = np.zeros(n_slots, dtype=np.int64)
            row = np.zeros(n_slots, dtype=np.int64)
            in_view = np.zeros(n_slots, dtype=bool)
            safe = np.where(inside_full[:, None], pixels, 0.0)
            col[valid] = np.clip(np.floor((safe[:, 0] + 0.5) / reduction), 0, w - 1)
            row[valid] = np.clip(np.floor((safe[:, 1] + 0.5) / reduction), 0, h - 1)
            in_view[valid] = inside_full
            slot_pixel[c, in_view] = offsets[c] + row[in_view] * w + col[in_view]

            cell_in = in_view.reshape(n_cells, per)
            partly_outside[c] = (valid & ~in_view).reshape(n_cells, per).any(axis=1)
            has_view[c] = cell_in.any(axis=1)
            big = np.iinfo(np.int64).max
            canvas_row = row.reshape(n_cells, per) + canvas_rows[c]
            x0 = np.where(cell_in, col.reshape(n_cells, per), big).min(axis=1)
            y0 = np.where(cell_in, canvas_row, big).min(axis=1)
            x1 = np.where(cell_in, col.reshape(n_cells, per), -1).max(axis=1)
            y1 = np.where(cell_in, canvas_row, -1).max(axis=1)
            level[c] = len(levels) - 1
            for k in range(len(levels) - 1, FIRST_LEVEL - 1, -1):
                fits = has_view[c] & ((x1 >> k) - (x0 >> k) <= 1) & ((y1 >> k) - (y0 >> k) <= 1)
                level[c, fits] = k
            box_x[c], box_y[c] = np.where(has_view[c], x0, 0), np.where(has_view[c], y0, 0)
        top = int(level[has_view].max(initial=0))
        layout, start = [], 0
        for lw, lh in levels[FIRST_LEVEL : top + 1]:
            layout.append((start, lw, lh))
            start += lw * lh
        level_offset = np.array([o for o, _, _ in layout])
        level_width = np.array([lw for _, lw, _ in layout])
        at = level.clip(FIRST_LEVEL, top) - FIRST_LEVEL  # cells not in view: any level, masked below
        index = level_offset[at] + (box_y >> level) * level_width[at] + (box_x >> level)
        box_index = np.where(has_view, index, -1).astype(np.int32)
        return cls(grid, sizes, reduction, slot_pixel, valid, box_index, partly_outside, canvas_rows[:-1], canvas_shape, layout)

    @property
    def camera_count(self) -> int:
        return len(self.image_sizes)

    @property
    def pyramid_size(self) -> int:
        offset, w, h = self.level_layout[-1]
        return offset + w * h

    def new_matte_stack(self) -> MatteStack:
        """An empty packed buffer with one (H_c, W_c) view per camera to write mattes into."""
        buffer = np.zeros(sum(w * h for w, h in self.image_sizes) + 1, np.float32)
        views, start = [], 0
        for w, h in self.image_sizes:
            views.append(buffer[start : start + w * h].reshape(h, w))
            start += w * h
        return MatteStack(buffer, views)

    def pack(self, mattes: Sequence[np.ndarray], stack: MatteStack | None = None) -> MatteStack:
        """Copy per-camera (H_c, W_c) mattes, float in [0, 1], into a :class:`MatteStack`."""
        if len(mattes) != self.camera_count:
            raise ValueError(f"expected {self.camera_count} mattes (one per camera), got {len(mattes)}")
        stack = stack or self.new_matte_stack()
        for c, (matte, view) in enumerate(zip(mattes, stack.views)):
            if matte.shape != view.shape:
                raise ValueError(
                    f"camera {c}: matte of shape {matte.shape}, but the projection map expects {view.shape} "
                    f"(images at 1/{self.reduction} resolution)"
                )
            view[...] = matte
        return stack

    def bound_index(self, outside_value: float) -> np.ndarray:
        """(C, n_cells) int32 index into ``BoundPyramid.levels`` of each cell's matte upper bound,
        given the matte value ``outside_value`` that out-of-view samples read."""
        key = float(outside_value)
        if key not in self._bound_index:
            outside_slot, one_slot = self.pyramid_size, self.pyramid_size + 1
            index = np.where(self.cell_box_index < 0, outside_slot, self.cell_box_index)
            if key > 0:  # a partly hidden cell may read the outside value: bound it by 1
                index = np.where(self.cell_partly_outside, one_slot, index)
            self._bound_index[key] = index.astype(np.int32)
        return self._bound_index[key]


def _levels(width: int, height: int) -> list[tuple[int, int]]:
    """(width, height) of max-pyramid levels 0.. until a level is one pixel."""
    levels = [(width, height)]
    while levels[-1] != (1, 1):
        w, h = levels[-1]
        levels.append((-(-w // 2), -(-h // 2)))
    return levels


# uint8 level value -> its matte upper bound in [0, 1].
_LEVEL_VALUE = np.arange(256, dtype=np.float32) / np.float32(255.0)


class BoundPyramid:
    """Per-frame max pyramid of the matte canvas (module docstring), uint8.

    Attributes:
        canvas: (rows, columns) uint8, each camera's matte times 255 rounded up (unused rows
            and columns 0).
        pooled: (rows / 2, columns / 2) uint8, the max over each 2 x 2 block of the canvas.
        levels: (pyramid_size + 2,) uint8, level k >= ``FIRST_LEVEL`` at block (by, bx) holding
            the max over canvas blocks (by..by+1, bx..bx+1) of 2**k pixels, laid out as
            ``ProjectionMap.level_layout``; then two sentinels, the outside value and 255 (a
            bound of 1).

    Quantising and pooling read every matte pixel once and are bound by memory bandwidth, so
    they run on one thread (two threads measured no faster on 2 cores).
    """

    def __init__(self, canvas: np.ndarray, levels: np.ndarray) -> None:
        self.canvas = canvas
        self.pooled = np.zeros((canvas.shape[0] // 2, canvas.shape[1] // 2), np.uint8)
        self._row_pairs = np.zeros((canvas.shape[0] // 2, canvas.shape[1]), np.uint8)
        self.levels = levels

    @classmethod
    def empty(cls, projection: ProjectionMap) -> BoundPyramid:
        return cls(np.zeros(projection.canvas_shape, np.uint8), np.zeros(projection.pyramid_size + 2, np.uint8))

    def fill(self, projection: ProjectionMap, stack: MatteStack, outside_value: float) -> None:
        """Recompute the levels from ``stack``'s mattes."""
        columns = self.canvas.shape[1]
        for view, row in zip(stack.views, projection.canvas_rows):
            h, w = view.shape
            # |255 m + 0.5| rounded to the nearest integer is >= 255 m: the quantised value bounds m.
            if w == columns:  # the camera's canvas rows are contiguous: write them in place
                cv2.convertScaleAbs(view, dst=self.canvas[row : row + h], alpha=255.0, beta=0.5)
            else:
                self.canvas[row : row + h, :w] = cv2.convertScaleAbs(view, alpha=255.0, beta=0.5)
        # Level 0's blocks: the max over each 2 x 2 block, row pairs first (every camera's
        # block has an even number of rows, so no pair straddles two cameras).
        cv2.max(self.canvas[0::2], self.canvas[1::2], dst=self._row_pairs)
        np.maximum(self._row_pairs[:, 0::2], self._row_pairs[:, 1::2], out=self.pooled)
        pooled = self.pooled
        for offset, w, h in projection.level_layout:
            level = self.levels[offset : offset + w * h].reshape(h, w)
            cv2.dilate(pooled, _KERNEL_2X2, dst=level, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
            pooled = np.ascontiguousarray(level[::2, ::2])
        self.levels[-2] = 0 if not outside_value > 0 else 255
        self.levels[-1] = 255

    def surviving_cells(self, projection: ProjectionMap, outside_value: float, min_occupancy: float) -> np.ndarray:
        """(K,) int64 cells whose product-fused occupancy bound is at least ``min_occupancy``.

        Camera by camera: a cell leaves as soon as the running product of its bounds drops
        below ``min_occupancy`` (a later factor <= 1 cannot raise it), so later cameras only
        look at the few cells still alive."""
        index = projection.bound_index(outside_value)
        alive = np.arange(index.shape[1])
        bound = np.ones(alive.size, dtype=np.float32)
        for camera_index in index:
            bound *= _LEVEL_VALUE[self.levels[camera_index[alive]]]
            keep = bound >= min_occupancy
            alive, bound = alive[keep], bound[keep]
        return alive
