"""Evaluation metrics (sec. 4): classification scores and pose errors, as plain functions.

Every metric takes ``(truth, estimate)``. Inputs follow docs/conventions.md: quaternions wxyz
(..., 21, 4), joint positions in metres (..., 21, 3); position errors are reported in millimetres.
"""

from mvvbench.evaluation.alignment import yaw_aligned
from mvvbench.evaluation.classification import accuracy, confusion_matrix, mean_average_precision
from mvvbench.evaluation.pose_errors import (
    cumulative_position_error_mm,
    joint_angle_error_deg,
    joint_position_error_mm,
    mpjpe_mm,
    pa_mpjpe_mm,
    pck,
    per_frame_angle_error_deg,
    per_frame_position_error_mm,
    pose_error_summary,
    root_yaw_error_deg,
    yaw_aligned_mpjpe_mm,
)
from mvvbench.evaluation.temporal import temporal_errors_mm

__all__ = [
    "accuracy",
    "confusion_matrix",
    "cumulative_position_error_mm",
    "joint_angle_error_deg",
    "joint_position_error_mm",
    "mean_average_precision",
    "mpjpe_mm",
    "pa_mpjpe_mm",
    "pck",
    "per_frame_angle_error_deg",
    "per_frame_position_error_mm",
    "pose_error_summary",
    "root_yaw_error_deg",
    "temporal_errors_mm",
    "yaw_aligned",
    "yaw_aligned_mpjpe_mm",
]
