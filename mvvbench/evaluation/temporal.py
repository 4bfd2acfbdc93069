"""Temporal consistency (fig. 6): how much more an estimate jitters frame to frame than the truth."""

from __future__ import annotations

import numpy as np

from mvvbench.evaluation._checks import MM_PER_M, joint_arrays


def _mean_frame_to_frame_motion_mm(positions: np.ndarray) -> float:
    """Mean over joints and consecutive frame pairs of the joint's displacement, mm; (T, J, 3) metres."""
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).mean() * MM_PER_M)


def temporal_consistency(truth_m: np.ndarray, estimate_m: np.ndarray) -> dict[str, float]:
    """Frame-to-frame motion of truth and estimate, and their difference.

    Args:
        truth_m, estimate_m: (T, J, 3) positions of T >= 2 consecutive frames, metres.

    Returns:
        ``estimate_motion_mm`` and ``truth_motion_mm`` (mean absolute frame-to-frame joint
        displacement, mm) and ``jitter_mm`` = estimate minus truth: positive when the estimate
        moves more than the performer did, 0 for a perfect estimate.
    """
    p_true, p_est = joint_arrays(truth_m, estimate_m, 3, "joint positions")
    if p_est.ndim != 3 or p_est.shape[0] < 2:
        raise ValueError(f"expected positions of shape (T >= 2, J, 3), got {p_est.shape}")
    estimate = _mean_frame_to_frame_motion_mm(p_est)
    truth = _mean_frame_to_frame_motion_mm(p_true)
    return {"estimate_motion_mm": estimate, "truth_motion_mm": truth, "jitter_mm": estimate - truth}


def temporal_jitter_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> float:
    """``temporal_consistency(truth_m, estimate_m)["jitter_mm"]``: extra frame-to-frame motion, mm."""
    return temporal_consistency(truth_m, estimate_m)["jitter_mm"]
