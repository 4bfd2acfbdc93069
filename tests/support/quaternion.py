"""Quaternion helpers only the tests use (wxyz, ``(..., 4)``, as ``mvvbench.skeleton.quaternion``)."""

from __future__ import annotations

import numpy as np

from mvvbench.skeleton.quaternion import as_rotation, canonical, normalise


def inverse(q: np.ndarray) -> np.ndarray:
    """(..., 4) -> the inverse rotation (the conjugate of a unit quaternion)."""
    return canonical(normalise(q) * np.array([1.0, -1.0, -1.0, -1.0]))


def rotate(q: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors by (..., 4) quaternions (broadcast): ``R(q) @ v``."""
    q = np.asarray(q, dtype=np.float64)
    vectors = np.asarray(vectors, dtype=np.float64)
    shape = np.broadcast_shapes(q.shape[:-1], vectors.shape[:-1])
    rotations = as_rotation(np.array(np.broadcast_to(q, (*shape, 4))))
    return rotations.apply(np.array(np.broadcast_to(vectors, (*shape, 3))).reshape(-1, 3)).reshape(*shape, 3)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (radians, in [0, pi]) of ``a^-1 b`` for (..., 4) wxyz quaternions."""
    a, b = normalise(a), normalise(b)
    dot = np.abs(np.sum(a * b, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def to_axis_angle(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 3) rotation vectors, angle in [0, pi] radians."""
    q = np.asarray(q, dtype=np.float64)
    return as_rotation(q).as_rotvec().reshape(*q.shape[:-1], 3)


def to_euler(q: np.ndarray, sequence: str, *, degrees: bool = False) -> np.ndarray:
    """(..., 4) wxyz -> Euler angles (..., 3) in scipy's ``sequence`` (upper case intrinsic, lower extrinsic)."""
    q = np.asarray(q, dtype=np.float64)
    return as_rotation(q).as_euler(sequence, degrees=degrees).reshape(*q.shape[:-1], 3)
