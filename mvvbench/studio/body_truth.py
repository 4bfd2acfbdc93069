"""The studio's ground truth of occupancy: which voxel centres lie inside a synthetic performer.

A synthetic capture records each performer's proportions and clothing (metadata ``performers``)
and every frame's pose, so the solids the studio rendered (:func:`body_primitives`) can be
rebuilt for any frame and tested against points. World frame, metres.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from mvvbench.skeleton.joints import Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics_per_frame
from mvvbench.studio.performer import Performer, body_primitives
from mvvbench.studio.raycast import Primitives

_NO_COLOUR = np.zeros(3)


def points_inside(body: Primitives, points: np.ndarray) -> np.ndarray:
    """(M,) bool: which of the (M, 3) world points (metres) lie inside any of the body's solids."""
    points = np.asarray(points, dtype=np.float64)
    inside = np.zeros(len(points), dtype=bool)
    for a, b, r in zip(body.capsule_a, body.capsule_b, body.capsule_radius):
        lo, hi = np.minimum(a, b) - r, np.maximum(a, b) + r
        near = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
        ba = b - a
        s = np.clip((points[near] - a) @ ba / max(float(ba @ ba), 1e-12), 0.0, 1.0)
        closest = a + s[:, None] * ba
        inside[near[np.sum((points[near] - closest) ** 2, axis=1) <= r * r]] = True
    for centre, axes, radii in zip(body.ellipsoid_centre, body.ellipsoid_axes, body.ellipsoid_radii):
        local = (points - centre) @ axes / radii
        inside |= np.sum(local * local, axis=1) <= 1.0
    return inside


def recorded_performers(metadata_extra: dict[str, str]) -> dict[str, Performer] | None:
    """The performers a synthetic capture's metadata records, by name (None for real footage)."""
    text = metadata_extra.get("performers")
    if not text:
        return None
    performers = {}
    for entry in json.loads(text):
        skeleton = Skeleton.standard(float(entry["height_m"]), limb_scale=float(entry["limb_scale"]))
        performers[entry["name"]] = Performer(
            name=entry["name"],
            height_m=float(entry["height_m"]),
            limb_scale=float(entry["limb_scale"]),
            girth=float(entry["girth"]),
            skeleton=skeleton,
            bottom=entry["bottom"],
            sleeves=entry["sleeves"],
            skin=_NO_COLOUR,
            top_colour=_NO_COLOUR,
            bottom_colour=_NO_COLOUR,
            shoe_colour=_NO_COLOUR,
        )
    return performers


class CaptureBodies:
    """Every frame's body of a synthetic capture: solids and joints, rebuilt from its ground truth.

    ``available`` is False for real footage (no recorded performers or no ground-truth poses).
    """

    def __init__(self, capture: Any) -> None:
        performers = recorded_performers(capture.metadata.extra)
        self.available = performers is not None and bool(capture.has_poses)
        if not self.available:
            return
        poses = capture.poses()
        self._who = [performers.get(label.performer) for label in capture.labels()]
        self.joints, self._rotations = forward_kinematics_per_frame(poses.bone_offsets, poses.local_rotations, poses.root_positions)

    def body(self, frame: int) -> Primitives | None:
        """The solids of ``frame`` (None when the capture is not synthetic or the frame's performer is unknown)."""
        if not self.available or self._who[frame] is None:
            return None
        return body_primitives(self._who[frame], self.joints[frame], self._rotations[frame])
