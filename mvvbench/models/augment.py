"""Data augmentation on batches of spherical histograms, on the batch's device (sec. 3.2.1).

DA1 rolls each sample's longitude axis (the last axis) by a random whole number of bins;
DA2 is DA1 followed by Gaussian noise and a Gaussian blur whose scale is drawn per sample.

Convention (docs/conventions.md): longitude theta runs about +Z from +X towards +Y and the
columns are in increasing theta, so ``torch.roll(x, k, dims=-1)`` is the histogram of the
performer rotated by ``+k * 2 pi / W`` about +Z through the centroid. Regression targets
(joint positions relative to the centroid) are rotated by that same angle, or the
augmentation would corrupt the labels.

DFT histograms ``(5, N, N // 2 + 1)`` are already invariant to that rotation, so the roll is
skipped for them (DA1 is then the identity); DA2's noise and blur still apply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch

AugmentName = Literal["none", "da1", "da2"]
Representation = Literal["spatial", "dft"]


def representation_of(histogram_shape: tuple[int, ...]) -> Representation:
    """``"spatial"`` for square ``(..., N, N)`` histograms, ``"dft"`` for ``(..., N, N // 2 + 1)``."""
    h, w = histogram_shape[-2:]
    if w == h:
        return "spatial"
    if w == h // 2 + 1:
        return "dft"
    raise ValueError(f"histograms of {h} x {w} bins are neither spatial (N x N) nor DFT (N x N//2+1)")


def rotate_about_z(points: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """Rotate points about +Z (counter-clockwise seen from above, +X towards +Y).

    Args:
        points: (B, ..., 3) positions relative to the rotation axis, metres.
        angles: (B,) radians.

    Returns:
        (B, ..., 3) rotated positions, same dtype and device.
    """
    if points.shape[-1] != 3 or angles.shape != points.shape[:1]:
        raise ValueError(f"expected points (B, ..., 3) and angles (B,), got {tuple(points.shape)}, {tuple(angles.shape)}")
    shape = (-1,) + (1,) * (points.ndim - 2)
    c, s = torch.cos(angles).reshape(shape), torch.sin(angles).reshape(shape)
    x, y, z = points.unbind(-1)
    return torch.stack((c * x - s * y, s * x + c * y, z), dim=-1)


def longitude_roll(
    histograms: torch.Tensor, shifts: torch.Tensor, positions: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Roll each sample's longitude columns by ``shifts[b]`` bins and rotate its targets to match.

    Args:
        histograms: (B, C, H, W) spatial histograms, longitude along W.
        shifts: (B,) integer bins; column j of the result is column ``j - shifts[b]`` (mod W).
        positions: optional (B, J, 3) joint positions relative to the centroid, metres.

    Returns:
        The rolled histograms and the positions rotated by ``2 pi shifts / W`` about +Z
        (None when no positions were given).
    """
    B, W = histograms.shape[0], histograms.shape[-1]
    shifts = shifts.to(device=histograms.device, dtype=torch.long)
    if shifts.shape != (B,):
        raise ValueError(f"expected (B,) = ({B},) shifts, got {tuple(shifts.shape)}")
    columns = (torch.arange(W, device=histograms.device) - shifts[:, None]) % W  # (B, W)
    rolled = torch.gather(histograms, -1, columns[:, None, None, :].expand_as(histograms))
    if positions is None:
        return rolled, None
    angles = shifts.to(positions.dtype) * (2 * math.pi / W)
    return rolled, rotate_about_z(positions, angles.to(positions.device))


def _axis_blur_matrices(kernels: torch.Tensor, offsets: torch.Tensor, n: int, *, circular: bool) -> torch.Tensor:
    """(B, n, n) matrices applying each sample's kernel along an axis of n bins.

    Row i sums ``kernels[b, k] * x[i + offsets[k]]``, the index wrapped (circular) or clamped
    to the edge (replicate).
    """
    B = kernels.shape[0]
    source = torch.arange(n, device=kernels.device)[:, None] + offsets.long()[None, :]  # (n, K)
    source = source % n if circular else source.clamp(0, n - 1)
    matrices = torch.zeros(B, n, n, device=kernels.device, dtype=kernels.dtype)
    return matrices.scatter_add_(2, source[None].expand(B, n, -1), kernels[:, None, :].expand(B, n, -1))


def gaussian_blur(
    histograms: torch.Tensor, sigmas: torch.Tensor, *, circular_longitude: bool, max_sigma: float | None = None
) -> torch.Tensor:
    """Separable Gaussian blur of each sample's shells with its own scale.

    Args:
        histograms: (B, C, H, W) float.
        sigmas: (B,) standard deviation in bins (0 leaves a sample unchanged).
        circular_longitude: wrap around the last axis (longitude) instead of replicating its edges.
        max_sigma: an upper bound of ``sigmas`` that sizes the kernel (saves a device sync).

    Returns:
        (B, C, H, W) blurred histograms. Latitude rows always replicate their edges.

    The kernel is the Gaussian sampled at whole bins within ``ceil(3 max_sigma)`` and normalised.
    A per-sample kernel makes a grouped convolution slow on CPUs, so the circular longitude
    pass multiplies DFTs (the kernel wrapped onto W bins) and the edge-replicating passes
    multiply by a (B, n, n) matrix per axis: the same sums, a few times faster.
    """
    B, C, H, W = histograms.shape
    radius = max(1, math.ceil(3 * float(sigmas.max() if max_sigma is None else max_sigma)))
    offsets = torch.arange(-radius, radius + 1, device=histograms.device, dtype=histograms.dtype)
    safe = sigmas.to(histograms).clamp_min(1e-6)[:, None]
    kernels = torch.exp(-0.5 * (offsets[None, :] / safe) ** 2)
    kernels = kernels / kernels.sum(dim=1, keepdim=True)  # (B, K); sigma -> 0 gives a delta
    if circular_longitude:
        wrapped = torch.zeros(B, W, device=histograms.device, dtype=histograms.dtype)
        wrapped.index_add_(1, offsets.long() % W, kernels)  # tap k at column offsets[k] mod W
        spectrum = torch.fft.rfft(histograms, dim=-1) * torch.fft.rfft(wrapped, dim=-1)[:, None, None, :]
        x = torch.fft.irfft(spectrum, n=W, dim=-1)
    else:
        x = torch.matmul(histograms, _axis_blur_matrices(kernels, offsets, W, circular=False).transpose(1, 2)[:, None])
    return torch.matmul(_axis_blur_matrices(kernels, offsets, H, circular=False)[:, None], x)


@dataclass(frozen=True)
class Augmentation:
    """A batch augmentation: ``none``, ``da1`` (longitude roll) or ``da2`` (roll + noise + blur).

    Attributes:
        name: which strategy.
        noise_std: standard deviation of the additive Gaussian noise (DA2), in the units of the
            model's input, i.e. after the per-shell standardisation (so 0.1 is a tenth of a
            shell's spread over the training set).
        blur_sigma_min_deg, blur_sigma_max_deg: DA2's blur scale, drawn uniformly per sample,
            in degrees of latitude (a row spans 180 / H degrees, so the scale in bins follows
            the histogram's resolution); the blur uses the same number of bins along both axes.
    """

    name: AugmentName
    noise_std: float
    blur_sigma_min_deg: float
    blur_sigma_max_deg: float

    def __post_init__(self) -> None:
        if self.name not in ("none", "da1", "da2"):
            raise ValueError(f"unknown augmentation {self.name!r}; expected none, da1 or da2")
        if self.noise_std < 0 or not 0 <= self.blur_sigma_min_deg <= self.blur_sigma_max_deg:
            raise ValueError(
                f"bad DA2 parameters: noise_std={self.noise_std}, blur sigma [{self.blur_sigma_min_deg}, {self.blur_sigma_max_deg}] degrees"
            )

    def __call__(self, histograms: torch.Tensor, positions: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Augment a training batch with the global torch RNG (seeded by the trainer).

        Args:
            histograms: (B, C, H, W) standardised histograms, spatial or DFT (told by shape).
            positions: optional (B, J, 3) targets relative to the centroid, metres.

        Returns:
            Augmented histograms and correspondingly rotated positions (unchanged for DFT).
        """
        if self.name == "none":
            return histograms, positions
        B, H, W = histograms.shape[0], histograms.shape[-2], histograms.shape[-1]
        spatial = representation_of(tuple(histograms.shape)) == "spatial"
        if spatial:
            shifts = torch.randint(0, W, (B,), device=histograms.device)
            histograms, positions = longitude_roll(histograms, shifts, positions)
        if self.name == "da2":
            u = torch.rand(B, device=histograms.device, dtype=histograms.dtype)
            sigmas_deg = self.blur_sigma_min_deg + (self.blur_sigma_max_deg - self.blur_sigma_min_deg) * u
            if self.blur_sigma_max_deg > 0:
                histograms = gaussian_blur(
                    histograms, sigmas_deg * (H / 180.0), circular_longitude=spatial, max_sigma=self.blur_sigma_max_deg * H / 180.0
                )
            histograms = histograms + self.noise_std * torch.randn_like(histograms)
        return histograms, positions
