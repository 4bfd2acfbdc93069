"""The 21-joint Vicon-style hierarchy and a performer's skeleton (bone offsets).

Joint j's position is the origin of its frame; ``offsets[j]`` is that origin
relative to the parent joint, in the parent's frame at the rest pose (a T-pose,
facing +Y, left side towards -X, Z up), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "hips",
    "spine",
    "chest",
    "neck",
    "head",
    "left_shoulder",
    "left_upper_arm",
    "left_forearm",
    "left_hand",
    "right_shoulder",
    "right_upper_arm",
    "right_forearm",
    "right_hand",
    "left_upper_leg",
    "left_leg",
    "left_foot",
    "left_toe",
    "right_upper_leg",
    "right_leg",
    "right_foot",
    "right_toe",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}
_PARENT_NAMES: dict[str, str | None] = {
    "hips": None,
    "spine": "hips",
    "chest": "spine",
    "neck": "chest",
    "head": "neck",
    "left_shoulder": "chest",
    "left_upper_arm": "left_shoulder",
    "left_forearm": "left_upper_arm",
    "left_hand": "left_forearm",
    "right_shoulder": "chest",
    "right_upper_arm": "right_shoulder",
    "right_forearm": "right_upper_arm",
    "right_hand": "right_forearm",
    "left_upper_leg": "hips",
    "left_leg": "left_upper_leg",
    "left_foot": "left_leg",
    "left_toe": "left_foot",
    "right_upper_leg": "hips",
    "right_leg": "right_upper_leg",
    "right_foot": "right_leg",
    "right_toe": "right_foot",
}
PARENTS: tuple[int, ...] = tuple(-1 if p is None else JOINT_INDEX[p] for p in map(_PARENT_NAMES.get, JOINT_NAMES))
NUM_JOINTS = len(JOINT_NAMES)
# Each joint's children, in joint order (the hips and the chest branch; leaves have none).
CHILDREN: tuple[tuple[int, ...], ...] = tuple(tuple(k for k in range(NUM_JOINTS) if PARENTS[k] == j) for j in range(NUM_JOINTS))
# Joint index of each joint's left/right counterpart (itself on the midline).
MIRROR_INDEX: tuple[int, ...] = tuple(
    JOINT_INDEX[name.replace("left_", "@").replace("right_", "left_").replace("@", "right_")] for name in JOINT_NAMES
)

# Rest-pose proportions as fractions of standing height (from adult anthropometry tables).
_REST_DIRECTIONS_AND_FRACTIONS: dict[str, tuple[tuple[float, float, float], float]] = {
    "spine": ((0, 0, 1), 0.060),
    "chest": ((0, 0, 1), 0.110),
    "neck": ((0, 0, 1), 0.120),
    "head": ((0, 0, 1), 0.060),
    "left_shoulder": ((-1, 0, 0), 0.025),
    "left_upper_arm": ((-1, 0, 0), 0.105),
    "left_forearm": ((-1, 0, 0), 0.186),
    "left_hand": ((-1, 0, 0), 0.146),
    "right_shoulder": ((1, 0, 0), 0.025),
    "right_upper_arm": ((1, 0, 0), 0.105),
    "right_forearm": ((1, 0, 0), 0.186),
    "right_hand": ((1, 0, 0), 0.146),
    "left_upper_leg": ((-1, 0, 0), 0.055),
    "left_leg": ((0, 0, -1), 0.245),
    "left_foot": ((0, 0, -1), 0.246),
    "left_toe": ((0, 1, 0), 0.090),
    "right_upper_leg": ((1, 0, 0), 0.055),
    "right_leg": ((0, 0, -1), 0.245),
    "right_foot": ((0, 0, -1), 0.246),
    "right_toe": ((0, 1, 0), 0.090),
}
HIPS_HEIGHT_FRACTION = 0.530


@dataclass(frozen=True)
class Skeleton:
    """A performer's skeleton.

    Attributes:
        offsets: (21, 3) float64 rest-pose offsets of each joint from its parent, parent frame,
            metres; ``offsets[0]`` is the hips' rest position above the floor.
        names: joint names, ``JOINT_NAMES`` for the 21-joint body.
        parents: parent index per joint, -1 for the root.
    """

    offsets: np.ndarray
    names: tuple[str, ...] = JOINT_NAMES
    parents: tuple[int, ...] = PARENTS

    def __post_init__(self) -> None:
        offsets = np.asarray(self.offsets, dtype=np.float64)
        if offsets.shape != (len(self.names), 3):
            raise ValueError(f"expected offsets of shape ({len(self.names)}, 3), got {offsets.shape}")
        if len(self.parents) != len(self.names) or any(p >= i for i, p in enumerate(self.parents)):
            raise ValueError("parents must list each joint's parent before the joint itself")
        object.__setattr__(self, "offsets", offsets)

    @property
    def bone_lengths(self) -> np.ndarray:
        """(J,) metres; the root's entry is its rest height."""
        return np.linalg.norm(self.offsets, axis=1)

    @classmethod
    def standard(cls, height_m: float = 1.75, *, limb_scale: float = 1.0) -> Skeleton:
        """The 21-joint skeleton of a performer ``height_m`` tall; ``limb_scale`` lengthens arms and legs."""
        offsets = np.zeros((NUM_JOINTS, 3))
        offsets[0] = (0.0, 0.0, HIPS_HEIGHT_FRACTION * height_m)
        limbs = ("upper_arm", "forearm", "hand", "leg", "foot")
        for name, (direction, fraction) in _REST_DIRECTIONS_AND_FRACTIONS.items():
            scale = limb_scale if name.endswith(limbs) else 1.0
            offsets[JOINT_INDEX[name]] = np.asarray(direction, dtype=np.float64) * fraction * height_m * scale
        return cls(offsets)
