"""Joint positions of an embedding's estimate: forward kinematics over the performer's skeleton.

NN, PLE and the GP variants estimate local joint rotations only; positions follow from the
performer's bone offsets, with the root (hips) placed at the volume's centroid mu or at mu
plus a root offset (e.g. ``mean_root_offset`` of the training frames).
"""

from __future__ import annotations

import numpy as np

from mvvbench.skeleton.joints import NUM_JOINTS
from mvvbench.skeleton.kinematics import forward_kinematics_per_frame


def mean_root_offset(joint_positions: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """(3,) metres: the mean of hips minus centroid over training frames.

    Args:
        joint_positions: (N, 21, 3) world metres, ground truth.
        centroids: (N, 3) world metres, the volume centroid of each frame.
    """
    joint_positions = np.asarray(joint_positions, dtype=np.float64)
    centroids = np.asarray(centroids, dtype=np.float64)
    if joint_positions.ndim != 3 or joint_positions.shape[1:] != (NUM_JOINTS, 3) or len(joint_positions) == 0:
        raise ValueError(f"expected joint positions (N > 0, {NUM_JOINTS}, 3), got {joint_positions.shape}")
    if centroids.shape != (joint_positions.shape[0], 3):
        raise ValueError(f"expected centroids ({joint_positions.shape[0]}, 3), got {centroids.shape}")
    return (joint_positions[:, 0] - centroids).mean(axis=0)


def joint_positions_from_rotations(
    local_rotations: np.ndarray,
    bone_offsets: np.ndarray,
    centroids: np.ndarray,
    *,
    root_offset: np.ndarray | None = None,
) -> np.ndarray:
    """World joint positions of estimated local rotations.

    Args:
        local_rotations: (F, 21, 4) unit wxyz, each joint relative to its parent.
        bone_offsets: (F, 21, 3) per-frame or (21, 3) shared rest offsets, parent frame, metres.
        centroids: (F, 3) world metres; the root (hips) is placed here ...
        root_offset: ... plus this (3,) or (F, 3) world offset in metres (default 0).

    Returns:
        (F, 21, 3) float64 world positions, metres.
    """
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    if local_rotations.ndim != 3:
        raise ValueError(f"expected local rotations (F, {NUM_JOINTS}, 4) wxyz, got {local_rotations.shape}")
    frames = local_rotations.shape[0]
    offsets = np.asarray(bone_offsets, dtype=np.float64)
    if offsets.shape == (NUM_JOINTS, 3):
        offsets = np.broadcast_to(offsets, (frames, NUM_JOINTS, 3))
    roots = np.asarray(centroids, dtype=np.float64)
    if roots.shape != (frames, 3):
        raise ValueError(f"expected centroids ({frames}, 3), got {roots.shape}")
    if root_offset is not None:
        shift = np.asarray(root_offset, dtype=np.float64)
        if shift.shape not in ((3,), (frames, 3)):
            raise ValueError(f"expected root offset (3,) or ({frames}, 3), got {shift.shape}")
        roots = roots + shift
    positions, _ = forward_kinematics_per_frame(offsets, local_rotations, roots)
    return positions
