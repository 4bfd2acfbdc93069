"""Reference poses that bracket Table 2's methods: a floor (MEAN) and a ceiling (ORACLE).

MEAN predicts one pose for every frame: the sign-aligned mean of the training rotations per
joint, renormalised. It is what a method that learnt nothing from the descriptor would give.
ORACLE looks at the test frame's true rotations and returns the training frame whose
rotations are closest (mean joint angle): the best any method that retrieves training poses
could do, so it measures how well the training sequences cover the test motion.
Quaternions are wxyz, (..., 21, 4), local (each joint relative to its parent).
"""

from __future__ import annotations

import numpy as np

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import NUM_JOINTS

_CHUNK_ELEMENTS = 1 << 22  # query x training angles held at once, per joint


def _check_rotations(rotations: np.ndarray, name: str) -> np.ndarray:
    rotations = np.asarray(rotations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (NUM_JOINTS, 4) or len(rotations) == 0:
        raise ValueError(f"expected {name} of shape (F > 0, {NUM_JOINTS}, 4) wxyz, got {rotations.shape}")
    return rotations


def mean_pose(rotations: np.ndarray) -> np.ndarray:
    """(21, 4) unit wxyz: per joint, the mean of ``rotations`` (N, 21, 4) after aligning signs, renormalised."""
    rotations = _check_rotations(rotations, "training rotations")
    return quat.weighted_average(rotations, axis=0)


def nearest_pose_indices(query: np.ndarray, training: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each query pose, the training pose of least mean joint angle.

    Args:
        query: (M, 21, 4) wxyz rotations (e.g. a test sequence's ground truth).
        training: (T, 21, 4) wxyz rotations of the training frames.

    Returns:
        indices (M,) int64 into ``training``, and the (M,) mean joint angle to it, degrees.
    """
    query = quat.normalise(_check_rotations(query, "query rotations"))
    training = quat.normalise(_check_rotations(training, "training rotations"))
    M, T = len(query), len(training)
    indices = np.empty(M, dtype=np.int64)
    angles = np.empty(M)
    rows = max(1, _CHUNK_ELEMENTS // T)
    for start in range(0, M, rows):
        stop = min(M, start + rows)
        total = np.zeros((stop - start, T))
        for joint in range(NUM_JOINTS):
            dot = np.abs(query[start:stop, joint] @ training[:, joint].T)
            total += 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
        indices[start:stop] = np.argmin(total, axis=1)
        angles[start:stop] = total[np.arange(stop - start), indices[start:stop]] / NUM_JOINTS
    return indices, np.degrees(angles)
