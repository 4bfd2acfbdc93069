"""DA1/DA2: a longitude roll is a rotation of the performer about +Z, and CNN2's targets follow it."""

import math

import numpy as np
import pytest
import torch
from scipy import ndimage

from mvvbench.models.augment import Augmentation, gaussian_blur, longitude_roll, rotate_about_z
from mvvbench.volume.histogram import shell_edges, spherical_histogram

N = 16
EDGES = shell_edges(1.0)


def histograms_of(points: np.ndarray) -> torch.Tensor:
    """(B, J, 3) points relative to the centroid -> (B, 5, N, N) spherical histograms, one voxel per point."""
    return torch.from_numpy(
        np.stack([spherical_histogram(p, np.ones(len(p)), np.zeros(3), bins=N, edges=EDGES, steepness=20.0, threshold=0.5) for p in points])
    )


def joint_positions(batch: int, seed: int = 0) -> np.ndarray:
    """(B, 21, 3) float64 points inside the histogram's outer shell, metres."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.55, 0.55, size=(batch, 21, 3))


def test_quarter_turn_roll_rotates_the_targets_by_90_degrees_about_z():
    points = joint_positions(4)
    rolled, rotated = longitude_roll(histograms_of(points), torch.full((4,), N // 4), torch.from_numpy(points))
    expected = np.stack([-points[..., 1], points[..., 0], points[..., 2]], axis=-1)  # +X -> +Y
    np.testing.assert_allclose(rotated.numpy(), expected, atol=1e-12)
    assert torch.equal(rolled, histograms_of(rotated.numpy()))


def test_random_da1_keeps_every_sample_consistent_with_its_rotated_targets():
    torch.manual_seed(0)
    points = joint_positions(32, seed=1)
    histograms = histograms_of(points)
    augmented, rotated = Augmentation("da1", noise_std=0.0, blur_sigma_min_deg=0.0, blur_sigma_max_deg=0.0)(
        histograms, torch.from_numpy(points)
    )
    assert torch.equal(augmented, histograms_of(rotated.numpy()))
    angles = torch.atan2(rotated[:, 0, 1], rotated[:, 0, 0]) - torch.atan2(
        torch.from_numpy(points[:, 0, 1]), torch.from_numpy(points[:, 0, 0])
    )
    steps = torch.round(torch.remainder(angles, 2 * math.pi) / (2 * math.pi / N)) % N
    assert len(torch.unique(steps)) > 4  # the shifts really are random per sample
    assert torch.allclose(torch.linalg.vector_norm(rotated, dim=-1), torch.linalg.vector_norm(torch.from_numpy(points), dim=-1))


def test_rotate_about_z_keeps_height_and_turns_x_towards_y():
    points = torch.tensor([[[1.0, 0.0, 0.3]], [[0.0, 2.0, -1.0]]])
    out = rotate_about_z(points, torch.tensor([math.pi / 2, math.pi]))
    assert torch.allclose(out, torch.tensor([[[0.0, 1.0, 0.3]], [[0.0, -2.0, -1.0]]]), atol=1e-6)


def test_da1_is_the_identity_on_dft_histograms_and_da2_still_perturbs_them():
    torch.manual_seed(0)
    dft = torch.rand(8, 5, N, N // 2 + 1)
    targets = torch.randn(8, 21, 3)
    same, same_targets = Augmentation("da1", noise_std=0.0, blur_sigma_min_deg=0.0, blur_sigma_max_deg=0.0)(dft, targets)
    assert torch.equal(same, dft) and torch.equal(same_targets, targets)
    noisy, kept_targets = Augmentation("da2", noise_std=0.1, blur_sigma_min_deg=0.0, blur_sigma_max_deg=5.0)(dft, targets)
    assert not torch.allclose(noisy, dft, atol=1e-3)
    assert torch.equal(kept_targets, targets)


def test_none_leaves_the_batch_untouched():
    x, y = torch.rand(2, 5, N, N), torch.rand(2, 21, 3)
    assert Augmentation("none", noise_std=0.0, blur_sigma_min_deg=0.0, blur_sigma_max_deg=0.0)(x, y) == (x, y)


def test_blur_wraps_around_longitude_and_keeps_the_mass():
    x = torch.zeros(2, 1, 8, 16)
    x[:, :, 4, 0] = 1.0
    blurred = gaussian_blur(x, torch.tensor([1.0, 0.0]), circular_longitude=True)
    assert blurred[0, 0, 4, -1] > 0.05 and blurred[0, 0, 4, -1] == pytest.approx(blurred[0, 0, 4, 1].item())
    assert blurred[0].sum().item() == pytest.approx(1.0, abs=1e-5)
    assert torch.allclose(blurred[1], x[1], atol=1e-6)  # sigma 0: unchanged


@pytest.mark.parametrize("circular", [True, False])
def test_blur_is_scipys_truncated_gaussian_filter_per_sample(circular):
    rng = np.random.default_rng(0)
    x = rng.random((3, 2, 12, 20)).astype(np.float32)
    sigmas = np.array([0.6, 1.3, 2.0])
    radius = math.ceil(3 * sigmas.max())
    blurred = gaussian_blur(torch.from_numpy(x), torch.from_numpy(sigmas), circular_longitude=circular).numpy()
    for b, sigma in enumerate(sigmas):
        # scipy's radius is int(truncate * sigma + 0.5): the same taps as ours; rows replicate ("nearest")
        expected = ndimage.gaussian_filter1d(x[b], sigma, axis=-1, mode="wrap" if circular else "nearest", truncate=radius / sigma)
        expected = ndimage.gaussian_filter1d(expected, sigma, axis=-2, mode="nearest", truncate=radius / sigma)
        np.testing.assert_allclose(blurred[b], expected, atol=1e-5)


def test_da2_blur_scale_is_drawn_per_sample():
    torch.manual_seed(0)
    x = torch.zeros(16, 1, 32, 32)
    x[:, :, 16, 16] = 1.0
    out, _ = Augmentation("da2", noise_std=0.0, blur_sigma_min_deg=0.0, blur_sigma_max_deg=20.0)(x)
    peaks = out.amax(dim=(1, 2, 3))
    assert peaks.max() - peaks.min() > 0.2


def test_bad_augmentation_settings_are_refused():
    with pytest.raises(ValueError, match="unknown augmentation 'da3'"):
        Augmentation("da3", noise_std=0.0, blur_sigma_min_deg=0.0, blur_sigma_max_deg=0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="bad DA2 parameters"):
        Augmentation("da2", noise_std=0.1, blur_sigma_min_deg=3.0, blur_sigma_max_deg=1.0)
