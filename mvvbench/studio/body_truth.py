"""The studio's ground truth of occupancy: which voxel centres lie inside a synthetic performer.

A synthetic capture records each performer's proportions and clothing (metadata ``performers``)
and every frame's pose, so the solids the studio rendered (:func:`body_primitives`) can be
rebuilt for any frame and tested against points. World frame, metres.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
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
            name=entry["name"], height_m=float(entry["height_m"]), limb_scale=float(entry["limb_scale"]),
            girth=float(entry["girth"]), skeleton=skeleton, bottom=entry["bottom"], sleeves=entry["sleeves"],
            skin=_NO_COLOUR, top_colour=_NO_COLOUR, bottom_colour=_NO_COLOUR, shoe_colour=_NO_COLOUR,
        )  # fmt: skip
    return performers


def capture_bodies(capture: Any, frames: np.ndarray | None = None) -> Iterator[tuple[int, Primitives, np.ndarray]]:
    """(frame index, the performer's solids, (21, 3) joint positions in metres) of a synthetic capture.

    Yields nothing when the capture is not synthetic (no recorded performers or no ground truth).
    """
    performers = recorded_performers(capture.metadata.extra)
    if performers is None or not capture.has_poses:
        return
    poses = capture.poses()
    labels = capture.labels()
    frames = np.arange(capture.frame_count) if frames is None else np.asarray(frames)
    positions, rotations = forward_kinematics_per_frame(
        poses.bone_offsets[frames], poses.local_rotations[frames], poses.root_positions[frames]
    )
    for k, i in enumerate(frames):
        who = performers.get(labels[int(i)].performer)
        if who is None:
            continue
        yield int(i), body_primitives(who, positions[k], rotations[k]), positions[k]
