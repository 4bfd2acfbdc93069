"""A motion clip on the 21-joint body: a performer's skeleton, per-frame local rotations, root path.

World frame Z up, performer facing +Y at rest, metres; quaternions wxyz (``mvvbench.skeleton.quaternion``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import NUM_JOINTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics


@dataclass(frozen=True)
class MotionClip:
    """Motion of one performer on the 21-joint body.

    Attributes:
        skeleton: the performer's bone offsets (21, 3), metres.
        local_rotations: (F, 21, 4) float64 wxyz, each joint relative to its parent.
        root_positions: (F, 3) float64 world position of the hips, metres, Z up.
        frame_rate: frames per second, Hz.
    """

    skeleton: Skeleton
    local_rotations: np.ndarray
    root_positions: np.ndarray
    frame_rate: float

    def __post_init__(self) -> None:
        q = np.asarray(self.local_rotations, dtype=np.float64)
        root = np.asarray(self.root_positions, dtype=np.float64)
        if q.ndim != 3 or q.shape[1:] != (NUM_JOINTS, 4):
            raise ValueError(f"expected local rotations (F, {NUM_JOINTS}, 4) wxyz, got {q.shape}")
        if root.shape != (q.shape[0], 3):
            raise ValueError(f"expected root positions ({q.shape[0]}, 3), got {root.shape}")
        if not self.frame_rate > 0:
            raise ValueError(f"frame rate must be positive, got {self.frame_rate}")
        object.__setattr__(self, "local_rotations", q)
        object.__setattr__(self, "root_positions", root)

    @property
    def frame_count(self) -> int:
        return self.local_rotations.shape[0]

    def positions(self) -> np.ndarray:
        """(F, 21, 3) global joint positions, world frame, metres."""
        return forward_kinematics(self.skeleton, self.local_rotations, self.root_positions)[0]

    def resampled(self, frame_rate: float) -> MotionClip:
        """The clip at ``frame_rate`` Hz: slerp between neighbouring frames, linear root."""
        if self.frame_count < 2:
            return MotionClip(self.skeleton, self.local_rotations, self.root_positions, frame_rate)
        duration = (self.frame_count - 1) / self.frame_rate
        times = np.arange(0.0, duration + 1e-9, 1.0 / frame_rate)
        source = times * self.frame_rate
        lo = np.minimum(np.floor(source).astype(int), self.frame_count - 2)
        frac = source - lo
        q = quat.slerp(self.local_rotations[lo], self.local_rotations[lo + 1], frac[:, None])
        root = self.root_positions[lo] * (1 - frac[:, None]) + self.root_positions[lo + 1] * frac[:, None]
        return MotionClip(self.skeleton, q, root, frame_rate)
