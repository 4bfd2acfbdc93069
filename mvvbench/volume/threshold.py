"""Dynamic threshold (eqs. 8-9, read as in docs/method.md): the valley of the occupancy histogram.

``s(tau) = #{i : p_i > tau}`` on a grid of levels ``tau_0 = 0 < tau_1 < ... < tau_{L-1} = 1``,
and ``D = argmax_tau ds/dtau``. Since ``s`` falls, ``-ds`` over a grid step is the number of
voxels whose occupancy lies in that step, so the argmax is the emptiest step of the
occupancy histogram. Read literally over all of [0, 1] that is any empty stretch, e.g. above
the brightest voxel, so we search the *valley between the two modes*:

1. ``counts[j] = s(tau_j) - s(tau_{j+1})``, the voxels with ``tau_j < p <= tau_{j+1}``.
2. The first step ``(0, tau_1]`` holds the empty mode; it is left out, which also makes the
   result independent of how many empty voxels were enumerated (coarse-to-fine carving skips
   voxels below ``tau_1`` when its ``min_occupancy <= tau_1``). Voxels with ``p = 0`` never
   count in ``s``, as in eq. 8.
3. The interior counts are smoothed by a Gaussian of ``smooth_bins`` steps.
4. Modes are the peaks of the smoothed counts whose prominence, in ``log(1 + count)``, is at
   least ``min_prominence`` of the largest one's (``scipy.signal.find_peaks``; a mode may sit at either end of the
   grid). The occupied mode is the highest-occupancy mode; the empty mode is the most
   prominent one below it (the first interior step when there is none, i.e. the empty mode
   lies wholly below ``tau_1``). ``D`` is the level at the minimum of the smoothed counts
   between the two (the middle of the minimum when it is flat), at the step's centre
   (geometric centre on a log grid).

``grid="log"`` spaces ``tau_1..tau_{L-1}`` geometrically from ``log_min`` to 1, so
``ds/dtau`` becomes ``ds/dlog(tau)``: product fusion over many views spreads occupancy over
decades (a performer whose matte reads 0.7 in each of 9 views has ``p ~ 0.04``), and a linear
grid would merge that mode with the empty one. ``grid="linear"`` is the literal reading.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

GRIDS = ("linear", "log")


@dataclass(frozen=True)
class ThresholdResult:
    """The dynamic threshold of one frame.

    Attributes:
        value: D in [0, 1] (the fallback when no valley was found).
        found: False when the frame had no interior occupancy (``value`` is the fallback).
        levels: (L,) float64 the tau grid.
        survivors: (L,) int64 s(tau) at each level.
        smoothed: (L - 1,) float64 smoothed counts per step (step 0 left at its raw count).
    """

    value: float
    found: bool
    levels: np.ndarray
    survivors: np.ndarray
    smoothed: np.ndarray


@lru_cache(maxsize=16)
def threshold_levels(levels: int, grid: str, log_min: float) -> np.ndarray:
    """(levels,) float64 read-only tau grid from 0 to 1 (``grid`` linear, or log from ``log_min``)."""
    if levels < 4:
        raise ValueError(f"the dynamic threshold needs at least 4 levels, got {levels}")
    if grid == "linear":
        taus = np.linspace(0.0, 1.0, levels)
    elif grid == "log":
        if not 0 < log_min < 1:
            raise ValueError(f"log_min must lie in (0, 1), got {log_min}")
        taus = np.concatenate([[0.0], np.geomspace(log_min, 1.0, levels - 1)])
    else:
        raise ValueError(f"grid must be one of {GRIDS}, got {grid!r}")
    taus.flags.writeable = False
    return taus


def dynamic_threshold(
    occupancy: np.ndarray,
    *,
    levels: int = 128,
    grid: str = "log",
    log_min: float = 1e-4,
    smooth_bins: float = 2.0,
    min_prominence: float = 0.1,
    fallback: float = 0.5,
) -> ThresholdResult:
    """D for one frame from its voxel occupancies.

    Args:
        occupancy: (M,) occupancy in [0, 1] of the enumerated voxels (voxels left out have p = 0,
            and p = 0 never counts in s(tau)).
        levels, grid, log_min: the tau grid (:func:`threshold_levels`).
        smooth_bins: Gaussian smoothing of the counts, in grid steps (0: none).
        min_prominence: a peak of the smoothed counts is a mode when its prominence is at least
            this fraction of the most prominent peak's.
        fallback: D when there is no interior occupancy.
    Returns:
        :class:`ThresholdResult`.
    """
    taus = threshold_levels(levels, grid, log_min)
    p = np.asarray(occupancy, dtype=np.float64).ravel()
    # counts[j] = #{tau_j < p <= tau_{j+1}}; s(tau_j) = number of voxels above tau_j.
    step = np.searchsorted(taus, p, side="left") - 1
    counts = np.bincount(step[step >= 0], minlength=levels - 1)[: levels - 1].astype(np.float64)
    survivors = np.concatenate([np.cumsum(counts[::-1])[::-1], [0]]).astype(np.int64)
    interior = counts[1:]
    smoothed = np.concatenate([counts[:1], gaussian_filter1d(interior, smooth_bins, mode="nearest") if smooth_bins > 0 else interior])
    if interior.sum() == 0:
        return ThresholdResult(float(fallback), False, taus, survivors, smoothed)
    centres = np.sqrt(taus[1:-1] * taus[2:]) if grid == "log" else 0.5 * (taus[1:-1] + taus[2:])
    valley = _valley(smoothed[1:], min_prominence)
    return ThresholdResult(float(centres[valley]), True, taus, survivors, smoothed)


def _valley(counts: np.ndarray, min_prominence: float) -> int:
    """Index of the minimum of ``counts`` between its empty and its occupied mode (docstring)."""
    # Prominence on log counts: the occupied mode is often orders of magnitude smaller than the
    # piles of nearly empty voxels, yet just as distinct. Zero padding lets a mode at either
    # end of the grid count as a peak.
    peaks, properties = find_peaks(np.log1p(np.concatenate([[0.0], counts, [0.0]])), prominence=0)
    peaks = peaks - 1
    prominence = properties["prominences"]
    significant = prominence >= min_prominence * prominence.max()
    occupied = int(peaks[significant].max())
    lower = significant & (peaks < occupied)
    empty = int(peaks[lower][np.argmax(prominence[lower])]) if lower.any() else 0
    search = counts[empty : occupied + 1]
    lowest = np.flatnonzero(search <= search.min() * (1 + 1e-9) + 1e-12)
    return empty + int(lowest[len(lowest) // 2])
