"""Forward kinematics over a skeleton; quaternions are wxyz (scalar first)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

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
    local = [Rotation.from_quat(local_rotations[:, j], scalar_first=True) for j in range(J)]
    glob: list[Rotation] = [local[0]]
    positions = np.zeros((F, J, 3))
    positions[:, 0] = root_positions
    for j in range(1, J):
        p = parents[j]
        positions[:, j] = positions[:, p] + glob[p].apply(offsets[:, j].copy())
        glob.append(glob[p] * local[j])
    rotations = np.stack([g.as_quat(scalar_first=True) for g in glob], axis=1)
    return positions, rotations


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
