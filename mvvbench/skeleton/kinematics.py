"""Forward kinematics over a skeleton; quaternions are wxyz (scalar first)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mvvbench.skeleton.joints import Skeleton


def forward_kinematics(
    skeleton: Skeleton, local_rotations: np.ndarray, root_positions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions and rotations.

    Args:
        skeleton: bone offsets (J, 3), metres.
        local_rotations: (F, J, 4) unit quaternions, wxyz, each joint relative to its parent.
        root_positions: (F, 3) world position of the root joint, metres.

    Returns:
        positions (F, J, 3) world frame, metres; global rotations (F, J, 4) wxyz.
    """
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    root_positions = np.asarray(root_positions, dtype=np.float64)
    J = len(skeleton.names)
    if local_rotations.ndim != 3 or local_rotations.shape[1:] != (J, 4):
        raise ValueError(f"expected local rotations (F, {J}, 4) wxyz, got {local_rotations.shape}")
    F = local_rotations.shape[0]
    if root_positions.shape != (F, 3):
        raise ValueError(f"expected root positions ({F}, 3), got {root_positions.shape}")
    local = [Rotation.from_quat(local_rotations[:, j], scalar_first=True) for j in range(J)]
    glob: list[Rotation] = [local[0]]
    positions = np.zeros((F, J, 3))
    positions[:, 0] = root_positions
    for j in range(1, J):
        p = skeleton.parents[j]
        positions[:, j] = positions[:, p] + glob[p].apply(np.tile(skeleton.offsets[j], (F, 1)))
        glob.append(glob[p] * local[j])
    rotations = np.stack([g.as_quat(scalar_first=True) for g in glob], axis=1)
    return positions, rotations
