"""Quaternion poses as vectors: sign alignment, weighted averaging, flattening for regression.

A rotation has two unit quaternions, q and -q. Averaging or regressing quaternion
components is only meaningful once every sample of a joint lies in one hemisphere, so these
helpers flip signs towards a reference before any arithmetic (``quaternion.align_signs``) and
renormalise afterwards (:func:`normalise_or_fallback`: regressed components may be near zero).
All quaternions are wxyz, poses are (..., 21, 4).
"""

from __future__ import annotations

import numpy as np

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import NUM_JOINTS

POSE_VECTOR_SIZE = NUM_JOINTS * 4


def mean_rotation_per_joint(poses: np.ndarray) -> np.ndarray:
    """(21, 4) unit wxyz: per joint, the eigenvector of ``sum_i q_i q_i^T`` of largest eigenvalue.

    This average (Markley et al. 2007) does not depend on the signs of the samples.
    ``poses``: (N, 21, 4) unit wxyz.
    """
    scatter = np.einsum("nji,njk->jik", poses, poses)
    _, vectors = np.linalg.eigh(scatter)
    mean = vectors[:, :, -1]
    return mean * np.where(mean[:, :1] < 0, -1.0, 1.0)


def normalise_or_fallback(poses: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit-norm quaternions from regressed components (..., 21, 4); near-zero ones become ``fallback``."""
    norms = np.linalg.norm(poses, axis=-1, keepdims=True)
    degenerate = norms < 1e-9
    safe = np.where(degenerate, 1.0, norms)
    return np.where(degenerate, np.broadcast_to(fallback, poses.shape), poses / safe)


def weighted_quaternion_average(poses: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-row weighted average of K poses, sign-aligned to each row's most weighted pose.

    Args:
        poses: (M, K, 21, 4) unit wxyz neighbours.
        weights: (M, K) non-negative, each row summing to 1.

    Returns:
        (M, 21, 4) unit wxyz.
    """
    anchor = poses[np.arange(poses.shape[0]), np.argmax(weights, axis=1)]  # (M, 21, 4)
    aligned = quat.align_signs(poses, anchor[:, None])
    mean = np.einsum("mk,mkji->mji", weights, aligned)
    return normalise_or_fallback(mean, anchor)


def to_vectors(poses: np.ndarray) -> np.ndarray:
    """(N, 84) components from (N, 21, 4) poses (joint-major, wxyz within a joint)."""
    return poses.reshape(poses.shape[0], POSE_VECTOR_SIZE)


def from_vectors(vectors: np.ndarray) -> np.ndarray:
    """(N, 21, 4) from (N, 84) components; inverse of ``to_vectors``."""
    return vectors.reshape(vectors.shape[0], NUM_JOINTS, 4)
