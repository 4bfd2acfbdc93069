"""Quaternion helpers on scipy's ``Rotation``; every quaternion here is **wxyz** (scalar first).

Arrays are ``(..., 4)`` float64 unit quaternions; conversions to and from scipy go through
``scalar_first=True``. The xyzw order appears only at the MCAP/Foxglove boundary
(``mvvbench.capture.messages``). Only the helpers the package calls live here; the tests' own
(angles between rotations, inverses, ...) are ``tests/support/quaternion.py``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _check(q: np.ndarray, name: str = "q") -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"expected {name} of shape (..., 4) wxyz, got {q.shape}")
    return q


def as_rotation(q: np.ndarray) -> Rotation:
    """(..., 4) wxyz -> a scipy ``Rotation`` over the flattened leading dimensions."""
    return Rotation.from_quat(_check(q).reshape(-1, 4), scalar_first=True)


def from_rotation(rotation: Rotation, shape: tuple[int, ...]) -> np.ndarray:
    """A scipy ``Rotation`` -> wxyz quaternions of leading shape ``shape``, scalar part >= 0."""
    return canonical(rotation.as_quat(scalar_first=True).reshape(*shape, 4))


def normalise(q: np.ndarray) -> np.ndarray:
    """(..., 4) -> unit quaternions; raises on a zero quaternion."""
    q = _check(q)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("cannot normalise a zero quaternion")
    return q / norm


def canonical(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz with the sign chosen so that w >= 0 (q and -q are the same rotation)."""
    q = _check(q)
    return np.where(q[..., :1] < 0, -q, q)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply b, then a), broadcasting over leading dimensions."""
    a, b = np.broadcast_arrays(_check(a, "a"), _check(b, "b"))
    shape = a.shape[:-1]
    return from_rotation(as_rotation(a) * as_rotation(b), shape)


def align_signs(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Flip each quaternion of ``q`` (..., 4) onto the hemisphere of ``reference`` (broadcast)."""
    q, reference = _check(q), _check(reference, "reference")
    dot = np.sum(q * reference, axis=-1, keepdims=True)
    return np.where(dot < 0, -q, q)


def weighted_average(q: np.ndarray, weights: np.ndarray | None = None, *, axis: int = 0) -> np.ndarray:
    """Weighted mean rotation of quaternions along ``axis`` (the averaged axis is removed).

    Signs are aligned to the highest-weight quaternion first (q and -q are one rotation),
    then the weighted sum is renormalised: accurate for rotations within a few tens of
    degrees of each other, as nearest-neighbour embeddings produce.
    ``q``: (..., K, ..., 4) wxyz; ``weights``: (K,) non-negative, not all zero.
    """
    q = np.moveaxis(_check(q), axis, 0)
    K = q.shape[0]
    w = np.ones(K) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (K,) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"expected {K} non-negative weights, not all zero, got {w}")
    aligned = align_signs(q, q[int(np.argmax(w))])
    mean = np.tensordot(w, aligned, axes=(0, 0))
    return canonical(normalise(mean))


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical linear interpolation from ``a`` (t = 0) to ``b`` (t = 1) along the shorter arc.

    ``a``, ``b``: (..., 4) wxyz; ``t``: scalar or array broadcasting against their leading shape.
    """
    a, b = normalise(a), normalise(b)
    b = align_signs(b, a)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.clip(np.sum(a * b, axis=-1, keepdims=True), -1.0, 1.0)
    theta = np.arccos(dot)
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-8
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return canonical(normalise(wa * a + wb * b))


def to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 3, 3) rotation matrices (column-vector convention)."""
    q = _check(q)
    return as_rotation(q).as_matrix().reshape(*q.shape[:-1], 3, 3)


def from_axis_angle(rotvec: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (axis times angle, radians) -> (..., 4) wxyz."""
    v = np.asarray(rotvec, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise ValueError(f"expected (..., 3) rotation vectors, got {v.shape}")
    return from_rotation(Rotation.from_rotvec(v.reshape(-1, 3)), v.shape[:-1])


def from_euler(sequence: str, angles: np.ndarray, *, degrees: bool = False) -> np.ndarray:
    """Euler angles (..., 3) in scipy's ``sequence`` (upper case intrinsic, lower extrinsic) -> wxyz."""
    a = np.asarray(angles, dtype=np.float64)
    return from_rotation(Rotation.from_euler(sequence, a.reshape(-1, 3), degrees=degrees), a.shape[:-1])


def minimal_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz: the smallest rotation taking direction ``u`` (..., 3) onto ``v`` (..., 3).

    Antiparallel inputs rotate by pi about an axis perpendicular to ``u``.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u, v = np.broadcast_arrays(u, v)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    opposite = w[..., 0] < 1e-9
    if np.any(opposite):
        # any axis perpendicular to u: cross with the basis vector u is least aligned with
        uo = u[opposite]
        basis = np.eye(3)[np.argmin(np.abs(uo), axis=-1)]
        perp = np.cross(uo, basis)
        axis[opposite] = perp / np.linalg.norm(perp, axis=-1, keepdims=True)
        w[opposite] = 0.0
    return canonical(normalise(np.concatenate([w, axis], axis=-1)))
