"""Ground truth from a motion clip at the video's frame times: slerp rotations, linear root."""

from __future__ import annotations

import numpy as np

from mvvbench.capture.format import FramePose
from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.kinematics import forward_kinematics
from mvvbench.skeleton.motion import MotionClip


def clip_positions(clip: MotionClip, times_s: np.ndarray) -> np.ndarray:
    """(T,) clip times, seconds -> (T,) fractional clip frame indices (NaN outside the clip)."""
    u = np.asarray(times_s, dtype=np.float64) * clip.frame_rate
    tolerance = 1e-6
    inside = (u >= -tolerance) & (u <= clip.frame_count - 1 + tolerance)
    return np.where(inside, np.clip(u, 0, clip.frame_count - 1), np.nan)


def poses_at(clip: MotionClip, times_s: np.ndarray) -> list[FramePose]:
    """The clip's poses at ``times_s`` (T,) seconds of clip time, all inside the clip.

    Rotations are slerped between the two neighbouring clip frames and the root interpolated
    linearly; positions are forward kinematics of the result, so they are consistent.
    """
    u = clip_positions(clip, times_s)
    if np.isnan(u).any():
        raise ValueError(f"times outside the clip (0 .. {(clip.frame_count - 1) / clip.frame_rate:.3f} s)")
    lo = np.minimum(np.floor(u).astype(int), max(clip.frame_count - 2, 0))
    hi = np.minimum(lo + 1, clip.frame_count - 1)
    frac = u - lo
    rotations = quat.slerp(clip.local_rotations[lo], clip.local_rotations[hi], frac[:, None])
    exact = frac == 0
    rotations[exact] = clip.local_rotations[lo[exact]]
    roots = clip.root_positions[lo] * (1 - frac[:, None]) + clip.root_positions[hi] * frac[:, None]
    positions, _ = forward_kinematics(clip.skeleton, rotations, roots)
    offsets = clip.skeleton.offsets
    return [FramePose(rotations[k], positions[k], roots[k], offsets) for k in range(len(u))]
