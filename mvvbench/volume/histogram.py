"""Multi-scale spherical histogram (eq. 7) and its DFT-magnitude variant (sec. 3.1.2).

Around the centroid mu, voxels fall in ``shells`` radial shells and an N x N grid of latitude
phi in [-pi/2, pi/2] (rows, south to north) by longitude theta in [0, 2 pi) about +Z from +X
towards +Y (columns), as docs/conventions.md fixes. A rotation of the performer about the
vertical axis through mu by ``2 pi k / N`` is therefore a circular shift of the columns by k.

Eq. 7 sums ``sigmoid(k (p_i - D))`` over the voxels of a bin. An empty voxel (p = 0) adds
``sigmoid(-k D)``, so a bin's value would grow with how many empty voxels it holds, i.e. with
its volume, not with the performer. We subtract that baseline by definition:

    S(shell, phi, theta) = sum_{i in bin} [sigmoid(k (p_i - D)) - sigmoid(-k D)]

which is eq. 7 minus ``n_bin * sigmoid(-k D)``. Empty voxels then add exactly 0, so only the
enumerated voxels of a hull need visiting (coarse-to-fine carving skips the empty ones), and
every bin is >= 0. A voxel with ``p < min_occupancy`` adds less than ``k * min_occupancy / 4``.
"""

from __future__ import annotations

import numpy as np

SPACINGS = ("linear", "log")


def shell_edges(r_max: float, *, shells: int = 5, spacing: str = "linear", log_inner_fraction: float = 1 / 16) -> np.ndarray:
    """(shells + 1,) float64 radii, metres: linear ``{0, 1/shells, ..., 1} * r_max``, or log:
    0 then ``shells`` radii spaced geometrically from ``log_inner_fraction * r_max`` to ``r_max``."""
    if not r_max > 0:
        raise ValueError(f"r_max must be positive, got {r_max}")
    if shells < 1:
        raise ValueError(f"need at least one shell, got {shells}")
    if spacing == "linear":
        return np.linspace(0.0, r_max, shells + 1)
    if spacing == "log":
        if not 0 < log_inner_fraction < 1:
            raise ValueError(f"log_inner_fraction must lie in (0, 1), got {log_inner_fraction}")
        return np.concatenate([[0.0], np.geomspace(log_inner_fraction * r_max, r_max, shells)])
    raise ValueError(f"spacing must be one of {SPACINGS}, got {spacing!r}")


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def spherical_histogram(
    positions: np.ndarray,
    occupancy: np.ndarray,
    centre: np.ndarray,
    *,
    bins: int,
    edges: np.ndarray,
    steepness: float,
    threshold: float,
) -> np.ndarray:
    """Baseline-subtracted eq. 7 (module docstring) of one frame.

    Args:
        positions: (M, 3) voxel centres, world metres.
        occupancy: (M,) occupancy in [0, 1]; voxels not given count as empty and add 0.
        centre: (3,) mu, world metres. Non-finite (an empty frame): the histogram is all zero.
        bins: N, latitude rows and longitude columns per shell.
        edges: (K + 1,) increasing shell radii, metres (:func:`shell_edges`); voxels at or
            beyond ``edges[-1]`` are left out.
        steepness: k of the sigmoid.
        threshold: D.
    Returns:
        (K, N, N) float32: shells, latitude rows (south to north), longitude columns.
    """
    edges = np.asarray(edges, dtype=np.float64)
    shells = edges.size - 1
    if bins < 1:
        raise ValueError(f"bins must be positive, got {bins}")
    out = np.zeros(shells * bins * bins, dtype=np.float64)
    centre = np.asarray(centre, dtype=np.float64)
    if not np.all(np.isfinite(centre)) or len(occupancy) == 0:
        return out.reshape(shells, bins, bins).astype(np.float32)
    offset = np.asarray(positions, dtype=np.float32) - centre.astype(np.float32)
    r2 = np.einsum("ij,ij->i", offset, offset)
    near = r2 < np.float32(edges[-1] ** 2)
    offset, r2 = offset[near], r2[near]
    p = np.asarray(occupancy, dtype=np.float32)[near]
    r = np.sqrt(r2)
    shell = np.searchsorted(edges[1:-1].astype(np.float32), r, side="right")
    dx, dy, dz = offset[:, 0], offset[:, 1], offset[:, 2]
    latitude = np.arctan2(dz, np.hypot(dx, dy))
    longitude = np.arctan2(dy, dx)
    row = np.minimum(((latitude + np.float32(np.pi / 2)) * np.float32(bins / np.pi)).astype(np.int64), bins - 1)
    col = np.floor(longitude * np.float32(bins / (2 * np.pi))).astype(np.int64) % bins
    weight = _sigmoid(steepness * (p - np.float32(threshold))) - _sigmoid(np.float32(-steepness * threshold))
    out += np.bincount((shell * bins + row) * bins + col, weights=weight, minlength=out.size)
    return out.reshape(shells, bins, bins).astype(np.float32)


def dft_histogram(histogram: np.ndarray) -> np.ndarray:
    """(..., N, N) spherical histogram -> (..., N, N // 2 + 1) float32 magnitude of the DFT of
    each latitude row along longitude: invariant to rotation about the vertical axis."""
    histogram = np.asarray(histogram)
    if histogram.ndim < 2:
        raise ValueError(f"expected (..., N, N) histograms, got shape {histogram.shape}")
    return np.abs(np.fft.rfft(histogram.astype(np.float64), axis=-1)).astype(np.float32)
