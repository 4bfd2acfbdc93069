"""Forward kinematics over a skeleton; quaternions are wxyz (scalar first)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mvvbench.skeleton.joints import MIRROR_INDEX, PARENTS, Skeleton


def forward_kinematics(skeleton: Skeleton, local_rotations: np.ndarray, root_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions and rotations of one skeleton over F frames.

    Args:
        skeleton: bone offsets (J, 3), metres.
        local_rotations: (F, J, 4) unit quaternions, wxyz, each joint relative to its parent.
        root_positions: (F, 3) world position of the root joint, metres.

    Returns:
        positions (F, J, 3) world frame, metres; global rotations (F, J, 4) wxyz.
    """
    F = np.asarray(local_rotations).shape[0]
    offsets = np.broadcast_to(skeleton.offsets, (F, *skeleton.offsets.shape))
    return forward_kinematics_per_frame(offsets, local_rotations, root_positions, parents=skeleton.parents)


def forward_kinematics_per_frame(
    offsets: np.ndarray,
    local_rotations: np.ndarray,
    root_positions: np.ndarray,
    *,
    parents: Sequence[int] = PARENTS,
) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics where every frame has its own bone offsets (several performers).

    Args:
        offsets: (F, J, 3) rest-pose offsets of each joint from its parent, parent frame, metres.
        local_rotations: (F, J, 4) unit quaternions, wxyz.
        root_positions: (F, 3) world position of the root joint, metres.
        parents: parent index per joint, -1 for the root, parents listed before children.

    Returns:
        positions (F, J, 3) world frame, metres; global rotations (F, J, 4) wxyz.
    """
    offsets = np.asarray(offsets, dtype=np.float64)
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    root_positions = np.asarray(root_positions, dtype=np.float64)
    J = len(parents)
    if local_rotations.ndim != 3 or local_rotations.shape[1:] != (J, 4):
        raise ValueError(f"expected local rotations (F, {J}, 4) wxyz, got {local_rotations.shape}")
    F = local_rotations.shape[0]
    if offsets.shape != (F, J, 3):
        raise ValueError(f"expected offsets ({F}, {J}, 3), got {offsets.shape}")
    if root_positions.shape != (F, 3):
        raise ValueError(f"expected root positions ({F}, 3), got {root_positions.shape}")
    if F == 0:
        return np.zeros((0, J, 3)), np.zeros((0, J, 4))
    # Plain array arithmetic over the frames (one small product per joint): a live estimate runs
    # this per frame, where a scipy Rotation per joint cost several times as much.
    norms = np.linalg.norm(local_rotations, axis=-1, keepdims=True)
    if np.any(norms == 0):
        raise ValueError("local rotations hold a zero quaternion")
    local = local_rotations / norms
    rotations = np.empty((F, J, 4))
    rotations[:, 0] = local[:, 0]
    for j in range(1, J):
        rotations[:, j] = np.einsum("ijk,fj,fk->fi", _HAMILTON, rotations[:, parents[j]], local[:, j])
    matrices = _rotation_matrices(rotations)
    positions = np.empty((F, J, 3))
    positions[:, 0] = root_positions
    for j in range(1, J):
        p = parents[j]
        positions[:, j] = positions[:, p] + np.einsum("fab,fb->fa", matrices[:, p], offsets[:, j])
    return positions, rotations


def _hamilton_constants() -> np.ndarray:
    """(4, 4, 4) T with the Hamilton product ``(a * b)_i = T[i, j, k] a_j b_k``, wxyz."""
    table = np.zeros((4, 4, 4))
    terms = [
        (0, 0, 0, 1),
        (0, 1, 1, -1),
        (0, 2, 2, -1),
        (0, 3, 3, -1),
        (1, 0, 1, 1),
        (1, 1, 0, 1),
        (1, 2, 3, 1),
        (1, 3, 2, -1),
        (2, 0, 2, 1),
        (2, 1, 3, -1),
        (2, 2, 0, 1),
        (2, 3, 1, 1),
        (3, 0, 3, 1),
        (3, 1, 2, 1),
        (3, 2, 1, -1),
        (3, 3, 0, 1),
    ]
    for i, j, k, sign in terms:
        table[i, j, k] = sign
    return table


_HAMILTON = _hamilton_constants()


def _rotation_matrices(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit wxyz quaternions -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def mirror_local_rotations(local_rotations: np.ndarray) -> np.ndarray:
    """The left/right mirror image of a pose: (..., 21, 4) wxyz -> (..., 21, 4) wxyz.

    Mirroring through the sagittal plane (x -> -x) maps a rotation's axis (x, y, z) to
    (x, -y, -z) and swaps each left joint with its right counterpart; the rest pose is
    symmetric, so the mirrored pose's joint positions are the original's with x negated.
    """
    q = np.asarray(local_rotations, dtype=np.float64)
    if q.shape[-2:] != (len(MIRROR_INDEX), 4):
        raise ValueError(f"expected (..., {len(MIRROR_INDEX)}, 4) wxyz, got {q.shape}")
    return q[..., list(MIRROR_INDEX), :] * np.array([1.0, 1.0, -1.0, -1.0])
