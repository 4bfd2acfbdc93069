"""PVH (eqs. 2-5): analytic shapes, fusions, views, distortion, coarse to fine vs dense."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter
from support.analytic import Sphere, UprightCylinder, camera_ring, mannequin, render_silhouette, voxelise

from mvvbench.capture.camera import Camera
from mvvbench.volume import ProjectionMap, VoxelGrid, probabilistic_visual_hull, weighted_centroid
from mvvbench.volume.hull import fuse

VOLUME_MIN, VOLUME_MAX = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 2.0])


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


@pytest.fixture(scope="module")
def grid() -> VoxelGrid:
    return VoxelGrid(VOLUME_MIN, VOLUME_MAX, 0.05)


@pytest.fixture(scope="module")
def ring() -> list[Camera]:
    return camera_ring(8, radius=4.0, target=(0.0, 0.0, 1.0))


@pytest.mark.parametrize(
    "solid",
    [Sphere((0.07, -0.03, 1.0), 0.5), UprightCylinder(0.04, 0.02, 0.3, 1.7, 0.35)],
    ids=["sphere", "upright_cylinder"],
)
def test_hull_of_analytic_solid_matches_its_voxelisation(solid, grid, ring) -> None:
    mattes = [render_silhouette(cam, solid).astype(np.float32) for cam in ring]
    hull = probabilistic_visual_hull(mattes, ProjectionMap.build(grid, ring))
    assert iou(hull.dense() >= 0.5, voxelise(solid, grid)) >= 0.8


def soft_mattes(cameras: list[Camera], solid, rng: np.random.Generator) -> list[np.ndarray]:
    """Blurred silhouettes between a background level 0.15 and a foreground level 0.85, plus noise."""
    mattes = []
    for cam in cameras:
        matte = 0.15 + 0.7 * gaussian_filter(render_silhouette(cam, solid).astype(np.float32), 1.5)
        mattes.append(np.clip(matte + rng.normal(0, 0.03, matte.shape), 0, 1).astype(np.float32))
    return mattes


def test_coarse_to_fine_equals_dense_within_min_occupancy(grid, ring) -> None:
    mattes = soft_mattes(ring, mannequin((0.1, -0.1, 0.1), heading=0.7), np.random.default_rng(0))
    projection = ProjectionMap.build(grid, ring)
    eps = 1e-4
    dense = probabilistic_visual_hull(mattes, projection, coarse_to_fine=False)
    carved = probabilistic_visual_hull(mattes, projection, coarse_to_fine=True, min_occupancy=eps)
    assert carved.slots.size < dense.slots.size / 10  # it did carve
    # Every voxel left out is below eps; every voxel kept has exactly the dense value.
    assert np.abs(carved.dense() - dense.dense()).max() < eps
    np.testing.assert_array_equal(carved.occupancy, dense.dense().ravel()[grid.slot_voxel[carved.slots]])
    drift = weighted_centroid(carved.positions, carved.occupancy) - weighted_centroid(dense.positions, dense.occupancy)
    assert np.linalg.norm(drift) < 1e-3  # metres


def test_coarse_to_fine_handles_padded_cells_and_ignored_views() -> None:
    grid = VoxelGrid(VOLUME_MIN, VOLUME_MAX + np.array([0.05, 0.1, 0.0]), 0.05, cell=4)  # 41 x 42 x 40 voxels
    assert grid.has_padding
    cameras = camera_ring(6, radius=2.5, target=(0.0, 0.0, 1.0), focal_px=90.0)
    mattes = soft_mattes(cameras, Sphere((0.9, 0.9, 1.0), 0.25), np.random.default_rng(1))
    projection = ProjectionMap.build(grid, cameras)
    for outside in ("zero", "ignore"):
        dense = probabilistic_visual_hull(mattes, projection, outside=outside, coarse_to_fine=False)
        carved = probabilistic_visual_hull(mattes, projection, outside=outside, coarse_to_fine=True)
        assert np.abs(carved.dense() - dense.dense()).max() < 1e-4


def test_coarse_to_fine_equals_dense_on_cameras_of_odd_and_mixed_image_sizes(grid) -> None:
    """Views of different widths and odd heights share one pyramid canvas (each camera's block
    padded to even rows): every cell bound still bounds the matte, so carving keeps the dense hull."""
    from mvvbench.volume import BoundPyramid

    cameras = camera_ring(3, radius=4.0, target=(0.0, 0.0, 1.0), focal_px=120.0, width=161, height=121) + camera_ring(
        3, radius=3.5, target=(0.0, 0.0, 1.0), heights=(1.4,), focal_px=90.0, width=100, height=75
    )
    mattes = soft_mattes(cameras, mannequin((0.05, 0.1, 0.05), heading=-0.4), np.random.default_rng(2))
    projection = ProjectionMap.build(grid, cameras)
    assert projection.canvas_shape[0] % 2 == 0 and projection.canvas_shape[1] % 2 == 0
    assert all(row % 2 == 0 for row in projection.canvas_rows)
    dense = probabilistic_visual_hull(mattes, projection, coarse_to_fine=False)
    carved = probabilistic_visual_hull(mattes, projection, coarse_to_fine=True, min_occupancy=1e-4)
    assert carved.slots.size < dense.slots.size
    assert np.abs(carved.dense() - dense.dense()).max() < 1e-4
    # Each cell's bound per camera is at least the matte at every pixel its voxels sample.
    stack = projection.pack(mattes)
    stack.buffer[-1] = 0.0
    pyramid = BoundPyramid.empty(projection)
    pyramid.fill(projection, stack, 0.0)
    bounds = pyramid.levels[projection.bound_index(0.0)].astype(np.float32) / 255  # (C, cells)
    samples = stack.buffer[projection.slot_pixel].reshape(len(cameras), grid.cell_count, -1).max(axis=2)
    assert (bounds >= samples).all()


def test_product_fusion_grows_with_evidence_and_paper_eq5_shrinks() -> None:
    evidence = np.linspace(0.0, 1.0, 11, dtype=np.float32)
    samples = np.tile(evidence, (9, 1))  # 9 views that agree, for 11 levels of evidence
    product = fuse(samples, fusion="product", outside="zero")
    literal = fuse(samples, fusion="paper_eq5", outside="zero")
    np.testing.assert_allclose(product, evidence**9, rtol=1e-5)
    assert np.all(np.diff(product) > 0) and product[0] == 0 and product[-1] == 1
    assert np.all(np.diff(literal) < 0)  # the printed eq. 5 falls as evidence grows
    np.testing.assert_allclose([literal[0], literal[-1]], [2.0**-9, (1 + np.e) ** -9], rtol=1e-5)


def test_voxels_outside_a_view_are_empty_unless_that_view_is_ignored(grid) -> None:
    # A narrow camera on +X sees only the middle of the volume; a wide ring sees everything.
    ring = camera_ring(4, radius=5.0, target=(0.0, 0.0, 1.0), focal_px=60.0)
    narrow = Camera.look_at("narrow", np.array([6.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), focal_px=800.0, width=80, height=60)
    cameras = [*ring, narrow]
    mattes = [np.ones((c.height, c.width), np.float32) for c in cameras]
    projection = ProjectionMap.build(grid, cameras)
    seen_by_narrow = (projection.slot_pixel[-1] < projection.slot_pixel.max())[grid.slot_voxel >= 0]
    assert 0 < seen_by_narrow.mean() < 0.5
    for fusion in ("product", "paper_eq5"):
        zero = probabilistic_visual_hull(mattes, projection, fusion=fusion, outside="zero", coarse_to_fine=False)
        ignore = probabilistic_visual_hull(mattes, projection, fusion=fusion, outside="ignore", coarse_to_fine=False)
        hidden = zero.dense().ravel()[grid.slot_voxel[zero.slots]] == 0
        np.testing.assert_array_equal(hidden, ~seen_by_narrow[zero.slots])
        assert np.all(ignore.occupancy > 0)


def test_projection_map_samples_the_pixel_cv2_projects_to(grid, ring) -> None:
    camera = Camera.look_at(
        "d",
        np.array([3.0, 2.0, 1.6]),
        np.array([0.0, 0.0, 1.0]),
        focal_px=150.0,
        width=160,
        height=120,
        dist=np.array([-0.25, 0.08, 0.001, -0.002, 0.0]),
    )
    import cv2

    for reduction in (1, 2, 4):
        projection = ProjectionMap.build(grid, [camera], reduction=reduction)
        slots = np.flatnonzero(projection.slot_pixel[0] < projection.slot_pixel.max())[::97]
        w, _ = projection.image_sizes[0]
        pixels = cv2.projectPoints(
            grid.slot_centres[slots].astype(np.float64), cv2.Rodrigues(camera.R)[0], camera.t, camera.K, camera.dist
        )[0]
        expected = np.floor((pixels.reshape(-1, 2) + 0.5) / reduction).astype(int)
        got = projection.slot_pixel[0, slots]
        np.testing.assert_array_equal(np.stack([got % w, got // w], axis=1), expected)


def test_distorted_rig_gives_the_same_hull_as_its_undistorted_twin(grid) -> None:
    """Barrel distortion (k1 = -0.4) moves the silhouettes by several pixels near the image edge.
    Honouring it gives the twin's hull (up to re-rasterising the silhouettes: IoU >= 0.85 with
    each other, and as close to the solid as the twin); projecting without it does not."""
    solid = mannequin((0.45, -0.35, 0.1), heading=0.3)
    rig = dict(radius=2.6, target=(0.0, 0.0, 1.0), focal_px=165.0, width=240, height=180)
    plain = camera_ring(8, **rig)
    distorted = camera_ring(8, **rig, dist=np.array([-0.4, 0.12, 0.002, -0.001, 0.0]))
    plain_mattes = [render_silhouette(c, solid).astype(np.float32) for c in plain]
    distorted_mattes = [render_silhouette(c, solid).astype(np.float32) for c in distorted]
    reference = probabilistic_visual_hull(plain_mattes, ProjectionMap.build(grid, plain)).dense() >= 0.5
    honoured = probabilistic_visual_hull(distorted_mattes, ProjectionMap.build(grid, distorted)).dense() >= 0.5
    ignored = probabilistic_visual_hull(distorted_mattes, ProjectionMap.build(grid, plain)).dense() >= 0.5
    truth = voxelise(solid, grid)
    assert iou(honoured, reference) >= 0.85
    assert iou(honoured, truth) >= iou(reference, truth) - 0.05
    assert iou(ignored, reference) < iou(honoured, reference) - 0.07
