"""Pose errors for Table 2 (sec. 4.1, eqs. 16-17): joint angles in degrees, positions in mm.

Every metric takes ``(truth, estimate)``, like scikit-learn's ``(y_true, y_pred)``.
Quaternions (``*_wxyz``) are wxyz, (..., 21, 4); positions (``*_m``) are metres, (..., 21, 3),
any common frame (world or centroid-relative, the same for estimate and truth) with +Z up.
Errors come back in degrees and millimetres.

Joint 0's (the hips') local rotation is the performer's orientation in the world, facing
(yaw about +Z) included, which a rotation-invariant descriptor cannot know. Beside the
paper's errors, the summary separates the facing out: the angle error over joints 1..20 and
the position error once the estimate is turned about the vertical through its root to the
truth's facing.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mvvbench.evaluation._checks import MM_PER_M, joint_arrays
from mvvbench.evaluation.alignment import yaw_aligned
from mvvbench.evaluation.temporal import temporal_errors_mm

# The names of :func:`pose_error_summary`'s figures (``docs/tracking.md``): the position errors every
# Table 2 cell has (``temporal.TEMPORAL_METRICS`` are the others), and the angle errors of the
# methods that estimate rotations (REG regresses positions only).
POSITION_METRICS: tuple[str, ...] = (
    "position_error_mm",
    "position_error_cumulative_mm",
    "position_error_yaw_aligned_mm",
    "pa_mpjpe_mm",
    "pck150_pct",
)
ROTATION_METRICS: tuple[str, ...] = ("angle_error_deg", "angle_error_nonroot_deg", "root_yaw_error_deg")


def joint_angle_error_deg(truth_wxyz: np.ndarray, estimate_wxyz: np.ndarray) -> np.ndarray:
    """Per-joint rotation angle between truth and estimate, degrees in [0, 180].

    ``q_r = q_est^-1 q_true`` and ``theta = 2 atan2(|q_r,v|, |q_r,w|)`` (eqs. 16-17); taking
    ``|q_r,w|`` makes q and -q the same rotation.

    Args:
        truth_wxyz, estimate_wxyz: (..., J, 4) quaternions, wxyz; need not be exactly unit norm.

    Returns:
        (..., J) float64 degrees.
    """
    q_true, q_est = joint_arrays(truth_wxyz, estimate_wxyz, 4, "quaternions")
    for name, q in (("estimate", q_est), ("ground truth", q_true)):
        norms = np.linalg.norm(q, axis=-1)
        if (norms < 1e-8).any():
            index = tuple(int(i) for i in np.argwhere(norms < 1e-8)[0])
            raise ValueError(f"the {name} holds a zero quaternion at index {index}")
    est = Rotation.from_quat(q_est.reshape(-1, 4), scalar_first=True)
    true = Rotation.from_quat(q_true.reshape(-1, 4), scalar_first=True)
    relative = (est.inv() * true).as_quat(scalar_first=True)
    angle = 2.0 * np.arctan2(np.linalg.norm(relative[:, 1:], axis=1), np.abs(relative[:, 0]))
    return np.degrees(angle).reshape(q_est.shape[:-1])


def per_frame_angle_error_deg(truth_wxyz: np.ndarray, estimate_wxyz: np.ndarray) -> np.ndarray:
    """(...,) mean over the J joints of ``joint_angle_error_deg`` of (..., J, 4) wxyz, degrees."""
    return joint_angle_error_deg(truth_wxyz, estimate_wxyz).mean(axis=-1)


def joint_position_error_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> np.ndarray:
    """Per-joint Euclidean distance, (..., J) float64 mm, from (..., J, 3) positions in metres."""
    p_true, p_est = joint_arrays(truth_m, estimate_m, 3, "joint positions")
    return np.linalg.norm(p_est - p_true, axis=-1) * MM_PER_M


def per_frame_position_error_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> np.ndarray:
    """(...,) mean per-joint position error of each frame, mm, from (..., J, 3) positions in metres."""
    return joint_position_error_mm(truth_m, estimate_m).mean(axis=-1)


def mpjpe_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> float:
    """Mean per-joint position error over all joints and frames, mm, from (..., J, 3) positions in metres."""
    return float(joint_position_error_mm(truth_m, estimate_m).mean())


def cumulative_position_error_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> float:
    """The paper's "total cumulative" error: sum over the J joints of a frame, mean over frames, mm.

    Args:
        truth_m, estimate_m: (..., J, 3) positions, metres.
    """
    return float(joint_position_error_mm(truth_m, estimate_m).sum(axis=-1).mean())


def _procrustes_aligned(p_true: np.ndarray, p_est: np.ndarray) -> np.ndarray:
    """``p_est`` (F, J, 3) moved onto ``p_true`` (F, J, 3) per frame by the least-squares similarity transform."""
    mu_est = p_est.mean(axis=1, keepdims=True)
    mu_true = p_true.mean(axis=1, keepdims=True)
    x = p_est - mu_est
    y = p_true - mu_true
    u, s, vt = np.linalg.svd(np.einsum("fji,fjk->fik", x, y))
    # A reflection would fit better but is no rigid motion: flip the weakest axis (Umeyama).
    sign = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    s[:, -1] *= sign
    u[:, :, -1] *= sign[:, None]
    rotation = np.einsum("fij,fjk->fik", u, vt)  # x @ rotation ~ y
    norm_x = (x**2).sum(axis=(1, 2))
    scale = np.where(norm_x > 0, s.sum(axis=1) / np.maximum(norm_x, 1e-300), 1.0)
    return scale[:, None, None] * np.einsum("fji,fik->fjk", x, rotation) + mu_true


def yaw_aligned_mpjpe_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> float:
    """MPJPE after ``yaw_aligned``: the position error left once the estimate faces the truth's way, mm.

    Args:
        truth_m, estimate_m: (..., J, 3) positions, metres, +Z up.
    """
    return mpjpe_mm(truth_m, yaw_aligned(truth_m, estimate_m))


def root_yaw_error_deg(truth_wxyz: np.ndarray, estimate_wxyz: np.ndarray) -> np.ndarray:
    """(...,) degrees in [0, 180]: the difference in facing (twist about world +Z) of the root rotations.

    Args:
        truth_wxyz, estimate_wxyz: (..., J, 4) wxyz local rotations; joint 0 is the root, in world axes.
    """
    q_true, q_est = joint_arrays(truth_wxyz, estimate_wxyz, 4, "quaternions")
    yaw_est = 2.0 * np.arctan2(q_est[..., 0, 3], q_est[..., 0, 0])
    yaw_true = 2.0 * np.arctan2(q_true[..., 0, 3], q_true[..., 0, 0])
    return np.degrees(np.abs((yaw_est - yaw_true + np.pi) % (2 * np.pi) - np.pi))


def pa_mpjpe_mm(truth_m: np.ndarray, estimate_m: np.ndarray) -> float:
    """MPJPE after aligning each estimated frame to the truth by scale, rotation and translation, mm.

    Args:
        truth_m, estimate_m: (..., J, 3) positions, metres.
    """
    p_true, p_est = joint_arrays(truth_m, estimate_m, 3, "joint positions")
    J = p_est.shape[-2]
    aligned = _procrustes_aligned(p_true.reshape(-1, J, 3), p_est.reshape(-1, J, 3))
    return mpjpe_mm(p_true.reshape(-1, J, 3), aligned)


def pck(truth_m: np.ndarray, estimate_m: np.ndarray, threshold_mm: float = 150.0) -> float:
    """Fraction in [0, 1] of joints (all frames) whose position error is below ``threshold_mm``.

    Args:
        truth_m, estimate_m: (..., J, 3) positions, metres.
        threshold_mm: distance in millimetres; must be positive.
    """
    if not threshold_mm > 0:
        raise ValueError(f"threshold_mm must be positive, got {threshold_mm}")
    return float((joint_position_error_mm(truth_m, estimate_m) < threshold_mm).mean())


def pose_error_summary(
    truth_m: np.ndarray,
    estimate_m: np.ndarray,
    truth_wxyz: np.ndarray | None = None,
    estimate_wxyz: np.ndarray | None = None,
) -> dict[str, float]:
    """The Table 2 metrics of one cell, keyed as docs/tracking.md names them.

    Args:
        truth_m, estimate_m: (T, J, 3) positions of consecutive test frames, metres.
        truth_wxyz, estimate_wxyz: (T, J, 4) wxyz local rotations, or None for methods without
            angles (REG).

    Returns:
        ``position_error_mm``, ``position_error_cumulative_mm``, ``position_error_yaw_aligned_mm``
        (``yaw_aligned_mpjpe_mm``), ``pa_mpjpe_mm``, ``pck150_pct`` (0-100), ``velocity_error_mm`` and
        ``acceleration_error_mm`` (``temporal_errors_mm``) and, with quaternions, ``angle_error_deg`` (all 21 joints), ``angle_error_nonroot_deg``
        (joints 1..20: the root's rotation, facing included, left out) and ``root_yaw_error_deg``.
    """
    summary = {
        "position_error_mm": mpjpe_mm(truth_m, estimate_m),
        "position_error_yaw_aligned_mm": yaw_aligned_mpjpe_mm(truth_m, estimate_m),
        "position_error_cumulative_mm": cumulative_position_error_mm(truth_m, estimate_m),
        "pa_mpjpe_mm": pa_mpjpe_mm(truth_m, estimate_m),
        "pck150_pct": 100.0 * pck(truth_m, estimate_m, threshold_mm=150.0),
        **temporal_errors_mm(truth_m, estimate_m),
    }
    if (truth_wxyz is None) != (estimate_wxyz is None):
        raise ValueError("pass both truth_wxyz and estimate_wxyz, or neither")
    if truth_wxyz is not None:
        angles = joint_angle_error_deg(truth_wxyz, estimate_wxyz)
        summary["angle_error_deg"] = float(angles.mean())
        summary["angle_error_nonroot_deg"] = float(angles[..., 1:].mean())
        summary["root_yaw_error_deg"] = float(root_yaw_error_deg(truth_wxyz, estimate_wxyz).mean())
    return summary
