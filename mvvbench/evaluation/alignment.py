"""Aligning an estimated pose to the truth's facing: a turn about the vertical through its root."""

from __future__ import annotations

import numpy as np

from mvvbench.evaluation._checks import joint_arrays


def yaw_aligned(truth_m: np.ndarray, estimate_m: np.ndarray) -> np.ndarray:
    """``estimate_m`` turned per frame about the vertical axis through its root (joint 0) to best match ``truth_m``.

    The angle minimising the squared joint distances has a closed form: with ``a`` the
    estimate's and ``b`` the truth's horizontal joint offsets from the estimate's root,
    ``theta = atan2(sum a x b, sum a . b)``; heights and the root stay where they are.

    Args:
        truth_m, estimate_m: (..., J, 3) positions, metres, +Z up.

    Returns:
        (..., J, 3) float64 aligned estimate, metres.
    """
    p_true, p_est = joint_arrays(truth_m, estimate_m, 3, "joint positions")
    root = p_est[..., :1, :2]
    a = p_est[..., :2] - root
    b = p_true[..., :2] - root
    cross = (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]).sum(axis=-1)
    dot = (a * b).sum(axis=(-1, -2))
    theta = np.arctan2(cross, dot)[..., None]
    cos, sin = np.cos(theta), np.sin(theta)
    aligned = p_est.copy()
    aligned[..., 0] = root[..., 0] + cos * a[..., 0] - sin * a[..., 1]
    aligned[..., 1] = root[..., 1] + sin * a[..., 0] + cos * a[..., 1]
    return aligned
