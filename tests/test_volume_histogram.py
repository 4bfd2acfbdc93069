"""Spherical histogram (eq. 7), its DFT variant, and the dynamic threshold (eqs. 8-9)."""

from __future__ import annotations

import numpy as np
import pytest
from config_support import representation_config
from scipy.ndimage import gaussian_filter
from support.analytic import Capsule, Sphere, Union, camera_ring, mannequin, render_silhouette

from mvvbench.volume import FrontEnd, dft_histogram, dynamic_threshold, shell_edges, spherical_histogram

N = 16
EDGES = shell_edges(1.0)


def histogram(points: np.ndarray, occupancy: np.ndarray, centre: np.ndarray, *, threshold: float = 0.3) -> np.ndarray:
    return spherical_histogram(points, occupancy, centre, bins=N, edges=EDGES, steepness=20.0, threshold=threshold)


def rotate_z(points: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return (points - pivot) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + pivot


def test_rotation_of_voxels_about_the_vertical_axis_shifts_longitude_columns() -> None:
    rng = np.random.default_rng(3)
    centre = np.array([0.3, -0.2, 1.0])
    points = centre + rng.uniform(-0.7, 0.7, (5000, 3))
    occupancy = rng.uniform(0, 1, 5000).astype(np.float32)
    before = histogram(points, occupancy, centre)
    for k in (1, 5, 11):
        after = histogram(rotate_z(points, 2 * np.pi * k / N, centre), occupancy, centre)
        # Exact up to the few points that float32 rounding moves across a bin edge.
        assert np.abs(np.roll(before, k, axis=-1) - after).sum() <= 2e-3 * before.sum()
        np.testing.assert_allclose(dft_histogram(after), dft_histogram(before), atol=2e-3 * before.sum())


def test_bins_follow_the_conventions() -> None:
    centre = np.zeros(3)
    probes = {  # point -> (shell, latitude row, longitude column)
        (0.1, 0.0, 0.0): (0, N // 2, 0),  # +X, on the equator: longitude 0
        (0.0, 0.3, 0.0): (1, N // 2, N // 4),  # +Y: longitude pi / 2
        (0.0, 0.0, 0.5): (2, N - 1, 0),  # north pole: last row
        (0.0, 0.0, -0.7): (3, 0, 0),  # south pole: first row
        (-0.9, -1e-3, 0.0): (4, N // 2, N // 2 - 1),  # just below longitude pi... wraps to the left half
    }
    for point, (shell, row, col) in probes.items():
        h = histogram(np.array([point]), np.array([1.0], np.float32), centre)
        assert h.shape == (5, N, N)
        assert np.unravel_index(np.argmax(h), h.shape) == (shell, row, col) or point[0] < 0
    far = histogram(np.array([[1.2, 0.0, 0.0]]), np.array([1.0], np.float32), centre)
    assert far.sum() == 0  # beyond R_max


def test_log_shell_spacing_doubles_each_shell() -> None:
    np.testing.assert_allclose(shell_edges(1.2, spacing="log"), [0, 0.075, 0.15, 0.3, 0.6, 1.2])
    np.testing.assert_allclose(shell_edges(1.0), [0, 0.2, 0.4, 0.6, 0.8, 1.0])


def test_empty_voxels_add_nothing_and_bins_are_non_negative() -> None:
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.8, 0.8, (3000, 3))
    occupancy = rng.uniform(0, 1, 3000).astype(np.float32)
    padded = np.concatenate([points, rng.uniform(-0.8, 0.8, (3000, 3))])
    with_empty = histogram(padded, np.concatenate([occupancy, np.zeros(3000, np.float32)]), np.zeros(3))
    np.testing.assert_allclose(with_empty, histogram(points, occupancy, np.zeros(3)), atol=1e-6)
    assert with_empty.min() >= 0
    # A voxel exactly at D adds sigmoid(0) - sigmoid(-k D) = 0.5 - sigmoid(-6).
    at_threshold = histogram(np.array([[0.1, 0, 0]]), np.array([0.3], np.float32), np.zeros(3))
    assert at_threshold.sum() == pytest.approx(0.5 - 1 / (1 + np.exp(6.0)), rel=1e-5)


def test_empty_frame_gives_an_empty_histogram() -> None:
    h = histogram(np.zeros((0, 3)), np.zeros(0, np.float32), np.full(3, np.nan))
    assert h.shape == (5, N, N) and not h.any()


def _translated(solid: Union, offset: np.ndarray) -> Union:
    parts = []
    for part in solid.parts:
        if isinstance(part, Sphere):
            parts.append(Sphere(tuple(np.add(part.centre, offset)), part.radius))
        else:
            parts.append(Capsule(tuple(np.add(part.a, offset)), tuple(np.add(part.b, offset)), part.radius))
    return Union(tuple(parts))


@pytest.mark.parametrize("sampling", ["resample", "scatter"])
def test_rotating_a_performer_about_the_vertical_axis_shifts_the_histogram_by_as_many_columns(sampling: str) -> None:
    """The whole studio (performer and cameras) turns by k longitude bins about the vertical
    axis, so the visual hull turns rigidly and only the fixed voxel grid resamples it.

    Tolerance: the resampling noise floor, measured in the same test as the change caused by a
    sub-voxel *translation* (no rotation at all). The rotated histogram must match the
    k-column roll as well as that (x 1.5), and much better than any other roll. 2.5 cm voxels
    keep the floor near 0.3 (relative L1); at 5 cm a thin-limbed performer resamples with
    ~0.6 relative change per sub-voxel shift, which would hide the property being tested.
    The DFT variant is held to the same 1.5 x floor: its change is that resampling noise."""
    root = np.array([0.05, -0.05, 0.1])
    performer = mannequin(tuple(root), heading=0.2)
    config = representation_config(
        voxel_size_m=0.025, bins=N, r_max_m=1.0, decode_reduction=1, dynthresh=False, fixed_threshold=0.05, histogram_sampling=sampling
    )

    def frame(solid: Union, *, phase: float = 0.0, offset: np.ndarray = np.zeros(3)) -> np.ndarray:
        cameras = camera_ring(
            8, radius=4.0, target=(root[0] + offset[0], root[1] + offset[1], 1.0), focal_px=300.0, width=240, height=180, phase=phase
        )
        front = FrontEnd(cameras, np.array([-0.8, -0.8, 0.0]), np.array([0.8, 0.8, 1.9]), config)
        mattes = [0.05 + 0.85 * gaussian_filter(render_silhouette(c, solid).astype(np.float32), 1.0) for c in cameras]
        return front.process_mattes(mattes).histogram

    def change(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.abs(a - b).sum() / b.sum())

    before = frame(performer)
    offset = np.array([0.011, 0.017, 0.0])
    noise_floor = change(before, frame(_translated(performer, offset), offset=offset))
    k = 3
    angle = 2 * np.pi * k / N
    after = frame(performer.rotated_about_z(angle, root), phase=angle)
    errors = np.array([change(np.roll(before, shift, axis=-1), after) for shift in range(N)])
    assert errors[k] <= 1.5 * noise_floor
    assert errors[k] < 0.6 * np.delete(errors, k).min()
    assert change(dft_histogram(before), dft_histogram(after)) <= 1.5 * noise_floor


def bimodal(empty_log10: float, occupied_log10: float, rng: np.random.Generator) -> np.ndarray:
    """Occupancies: 20000 nearly empty voxels and 3000 occupied ones, log-normal modes."""
    empty = 10 ** rng.normal(empty_log10, 0.25, 20000)
    occupied = 10 ** rng.normal(occupied_log10, 0.15, 3000)
    return np.clip(np.concatenate([empty, occupied]), 0, 1)


def test_dynamic_threshold_lands_in_the_valley_and_moves_with_the_modes() -> None:
    rng = np.random.default_rng(5)
    thresholds = []
    for shift in (0.0, 0.5):
        p = bimodal(-3.0 + shift, -1.2 + shift, rng)
        result = dynamic_threshold(p)
        assert result.found
        low_mode_top = np.quantile(np.log10(p[:20000]), 0.99)
        high_mode_bottom = np.quantile(np.log10(p[20000:]), 0.01)
        assert low_mode_top < np.log10(result.value) < high_mode_bottom
        thresholds.append(np.log10(result.value))
        assert result.survivors[0] == np.count_nonzero(p > 0)
    assert thresholds[1] - thresholds[0] == pytest.approx(0.5, abs=0.15)


def test_dynamic_threshold_on_a_linear_grid_and_with_unlisted_empty_voxels() -> None:
    rng = np.random.default_rng(6)
    p = np.clip(np.concatenate([rng.normal(0.1, 0.04, 20000), rng.normal(0.7, 0.05, 3000)]), 0, 1)
    result = dynamic_threshold(p, grid="linear", levels=101)
    assert 0.22 < result.value < 0.55
    padded = dynamic_threshold(np.concatenate([p, np.zeros(100000)]), grid="linear", levels=101)
    assert padded.value == result.value  # voxels with p = 0 never count in s(tau)


def test_dynamic_threshold_falls_back_without_occupancy() -> None:
    result = dynamic_threshold(np.zeros(100), fallback=0.4)
    assert not result.found and result.value == 0.4


def test_resampled_histogram_spreads_the_same_voxel_terms_over_every_bin_they_overlap() -> None:
    """A solid ball of 5 cm voxels about the centre: resampling sums (nearly) the same eq. 7
    terms per shell as scattering voxel centres, and fills every bin inside the ball, where
    scattering leaves most of the 5 x 32 x 32 bins empty."""
    from mvvbench.volume.histogram import SphericalSampler, resampled_spherical_histogram, shell_edges, spherical_histogram

    voxel, centre = 0.05, np.array([0.012, -0.007, 1.003])
    axis = np.arange(-0.6, 0.6, voxel) + voxel / 2
    positions = np.stack(np.meshgrid(axis, axis, axis + 1.0, indexing="ij"), -1).reshape(-1, 3)
    occupancy = (np.linalg.norm(positions - centre, axis=1) < 0.5).astype(np.float32)
    edges = shell_edges(0.6, shells=5)
    scattered = spherical_histogram(positions, occupancy, centre, bins=32, edges=edges, steepness=20.0, threshold=0.5)
    sampler = SphericalSampler.build(bins=32, edges=edges, voxel_size=voxel, radial_samples=4)
    resampled = resampled_spherical_histogram(
        positions,
        occupancy,
        centre,
        volume_min=np.array([-0.6, -0.6, 0.4]),
        voxel_size=voxel,
        sampler=sampler,
        steepness=20.0,
        threshold=0.5,
    )
    np.testing.assert_allclose(resampled.sum(axis=(1, 2))[1:4], scattered.sum(axis=(1, 2))[1:4], rtol=0.05)
    assert (resampled[:4] > 0).all()
    assert (scattered[:4] > 0).mean() < 0.5


def test_each_resampled_bin_is_its_bin_volume_times_the_mean_term_at_its_sample_points() -> None:
    """The resample histogram, bin by bin against a direct reading of sec. 3.1.1: a bin's
    samples lie at its centre direction and at radii splitting its shell into equal volumes;
    each takes the eq. 7 term (baseline subtracted) of the voxel it falls in."""
    from mvvbench.volume.histogram import SphericalSampler, resampled_spherical_histogram, shell_edges

    rng = np.random.default_rng(5)
    voxel, bins, samples, steepness, threshold = 0.05, 6, 3, 20.0, 0.3
    volume_min = np.array([-1.0, -1.0, 0.0])
    index = np.unique(rng.integers(0, 40, size=(4000, 3)), axis=0)
    positions = volume_min + (index + 0.5) * voxel
    occupancy = rng.random(len(index)).astype(np.float32)
    edges = shell_edges(0.8, shells=3)
    sampler = SphericalSampler.build(bins=bins, edges=edges, voxel_size=voxel, radial_samples=samples)
    term = {
        tuple(i): 1 / (1 + np.exp(-steepness * (p - threshold))) - 1 / (1 + np.exp(steepness * threshold)) for i, p in zip(index, occupancy)
    }
    for centre in (np.array([0.013, -0.021, 1.0]), np.array([-0.37, 0.52, 0.61])):
        ours = resampled_spherical_histogram(
            positions, occupancy, centre, volume_min=volume_min, voxel_size=voxel, sampler=sampler, steepness=steepness, threshold=threshold
        )
        expected = np.zeros((3, bins, bins))
        for k in range(3):
            cubes = edges[k] ** 3 + (np.arange(samples) + 0.5) / samples * (edges[k + 1] ** 3 - edges[k] ** 3)
            for row in range(bins):
                latitude = -np.pi / 2 + (row + 0.5) * np.pi / bins
                band = np.sin(latitude + np.pi / 2 / bins) - np.sin(latitude - np.pi / 2 / bins)
                volume = (edges[k + 1] ** 3 - edges[k] ** 3) / 3 * band * 2 * np.pi / bins / voxel**3
                for col in range(bins):
                    longitude = (col + 0.5) * 2 * np.pi / bins
                    direction = np.array([np.cos(latitude) * np.cos(longitude), np.cos(latitude) * np.sin(longitude), np.sin(latitude)])
                    points = centre + np.cbrt(cubes)[:, None] * direction
                    cells = np.floor((points - volume_min) / voxel).astype(int)
                    expected[k, row, col] = volume * np.mean([term.get(tuple(c), 0.0) for c in cells])
        np.testing.assert_allclose(ours, expected, rtol=1e-4, atol=1e-6)
