"""Temporal consistency (fig. 6) as video pose work measures it: velocity and acceleration errors.

The estimate and the truth are compared on root-relative positions, the estimate first turned
about the vertical to the truth's facing (``alignment.yaw_aligned``), so that the figures say how
the body's shape moves rather than where the root or the facing went (MPJPE and the root yaw error
cover those). The velocity error is the mean over joints and frames of
``|(p_est[t+1] - p_est[t]) - (p_true[t+1] - p_true[t])|`` (mm per frame, MPJVE of Pavllo et al.,
CVPR 2019), the acceleration error the same for second differences (mm per frame squared). Unlike
a difference of mean speeds, neither rewards an estimate that lags or collapses to a still pose:
an estimate standing still scores the truth's own mean speed.
"""

from __future__ import annotations

import numpy as np

from mvvbench.evaluation._checks import MM_PER_M, joint_arrays
from mvvbench.evaluation.alignment import yaw_aligned

# The names of :func:`temporal_errors_mm`'s figures.
TEMPORAL_METRICS: tuple[str, ...] = ("velocity_error_mm", "acceleration_error_mm")


def _root_relative(positions_m: np.ndarray) -> np.ndarray:
    return positions_m - positions_m[..., :1, :]


def _difference_error_mm(truth_m: np.ndarray, estimate_m: np.ndarray, order: int) -> float:
    difference = np.diff(estimate_m, n=order, axis=0) - np.diff(truth_m, n=order, axis=0)
    return float(np.linalg.norm(difference, axis=-1).mean() * MM_PER_M)


def temporal_errors_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> dict[str, float]:
    """``velocity_error_mm`` (mm per frame) and ``acceleration_error_mm`` (mm per frame squared).

    Args:
        truth_m, estimate_m: (T, J, 3) positions of T >= 3 consecutive frames, metres, +Z up;
            joint 0 is the root.

    Returns:
        Both errors over joints and frames of the root-relative, yaw-aligned positions (module
        docstring); 0 for a perfect estimate and for one off by a constant offset or facing.
    """
    p_true, p_est = joint_arrays(truth_m, estimate_m, 3, "joint positions")
    if p_est.ndim != 3 or p_est.shape[0] < 3:
        raise ValueError(f"expected positions of shape (T >= 3, J, 3), got {p_est.shape}")
    truth = _root_relative(p_true)
    estimate = _root_relative(yaw_aligned(p_true, p_est))
    return {
        "velocity_error_mm": _difference_error_mm(truth, estimate, 1),
        "acceleration_error_mm": _difference_error_mm(truth, estimate, 2),
    }
