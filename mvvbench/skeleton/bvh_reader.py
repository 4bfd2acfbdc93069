"""Reading BVH motion files onto the 21-joint body (:func:`load_bvh`).

Any hierarchy and channel order: the file is parsed (:mod:`~mvvbench.skeleton.bvh_file`), a joint
map (:mod:`~mvvbench.skeleton.bvh_joint_maps`) says which of its joints stand for ours, its length
unit comes from the map, the caller, or the performer's rest height, and its axes become ours (Z up,
facing +Y, metres). A file that already holds our 21 joints with our parents and T-pose bone
directions (one :func:`~mvvbench.skeleton.bvh_writer.save_bvh` wrote) keeps its rotations as they
are; any other is retargeted (:mod:`~mvvbench.skeleton.retarget`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.bvh_file import UNITS_IN_METRES, BvhError, BvhFile, axis_to_world, parse_bvh, rest_height
from mvvbench.skeleton.bvh_joint_maps import JointMap, choose_joint_map, load_joint_map
from mvvbench.skeleton.joints import CHILDREN, NUM_JOINTS, PARENTS, Skeleton
from mvvbench.skeleton.motion import MotionClip
from mvvbench.skeleton.retarget import mapped_tracks, retarget_rotations, retarget_skeleton

_PLAUSIBLE_HEIGHT_M = (0.9, 2.5)


def _infer_scale(bvh: BvhFile, up: np.ndarray) -> float:
    """Metres per file unit: the first of ``UNITS_IN_METRES`` giving a plausible rest height along ``up``."""
    height = rest_height(bvh, up)
    for unit, metres in UNITS_IN_METRES.items():
        if _PLAUSIBLE_HEIGHT_M[0] <= height * metres <= _PLAUSIBLE_HEIGHT_M[1]:
            return metres
    raise BvhError(
        f"{bvh.path}: cannot infer the length unit (rest height {height:g} file units fits none of "
        f"{sorted(UNITS_IN_METRES)}); pass scale= or set unit/scale in the joint map"
    )


def load_bvh(path: str | Path, *, joint_map: str | Path | Mapping | JointMap | None = None, scale: float | None = None) -> MotionClip:
    """Read a BVH file onto the 21-joint body (the method: the module docstring).

    Args:
        path: the BVH file.
        joint_map: a map name under ``conf/bvh/`` (e.g. ``"cmu"``), a YAML path, a mapping or a
            :class:`JointMap`; None picks the first named map whose joints the file has.
        scale: metres per file unit; overrides the map's ``unit``/``scale`` and the inference.

    Returns:
        A :class:`MotionClip` in our world frame (Z up), metres, at the file's frame rate.
    """
    bvh = parse_bvh(path)
    jmap = choose_joint_map(bvh) if joint_map is None else load_joint_map(joint_map)
    C = axis_to_world(jmap.up_axis, jmap.forward_axis)
    tracks = mapped_tracks(bvh, jmap.resolve(bvh), C)
    metres = scale if scale is not None else jmap.scale if jmap.scale is not None else _infer_scale(bvh, C[2])
    if not metres > 0:
        raise BvhError(f"{bvh.path}: scale must be positive, got {metres}")
    positions = tracks.positions @ C.T * metres
    basis = Rotation.from_matrix(C)
    global_ref = [basis * r * basis.inv() for r in tracks.rotations]
    plain = all(t is not None and not t.end_site for t in tracks.targets)
    mapped = [bvh.names.index(t.joint) for t in tracks.targets] if plain else []
    if plain and _is_our_hierarchy(bvh, mapped) and _chains_in_t_pose(bvh, mapped, C):
        skeleton = Skeleton(np.stack([C @ bvh.joints[m].offset * metres for m in mapped]))
        local = [global_ref[0]] + [global_ref[PARENTS[j]].inv() * global_ref[j] for j in range(1, NUM_JOINTS)]
        rotations = np.stack([quat.canonical(r.as_quat(scalar_first=True)) for r in local], axis=1)
    else:
        hips_offset = bvh.joints[bvh.names.index(tracks.targets[0].joint)].offset
        skeleton = retarget_skeleton(tracks.rest, hips_offset, C, metres)
        rotations = retarget_rotations(skeleton, positions, global_ref)
    return MotionClip(skeleton, rotations, positions[:, 0], _frame_rate(bvh.frame_time))


def _is_our_hierarchy(bvh: BvhFile, mapped: list[int]) -> bool:
    """True when the file holds exactly our 21 joints with our parents (e.g. written by save_bvh)."""
    if len(bvh.joints) != NUM_JOINTS or len(set(mapped)) != NUM_JOINTS:
        return False
    return all((bvh.joints[m].parent == -1) if PARENTS[j] < 0 else bvh.joints[m].parent == mapped[PARENTS[j]] for j, m in enumerate(mapped))


def _chains_in_t_pose(bvh: BvhFile, mapped: list[int], C: np.ndarray) -> bool:
    """True when every chain bone of the file points the way our T-pose does (identity = same pose)."""
    t_pose = Skeleton.standard(1.0).offsets
    for k in range(1, NUM_JOINTS):
        if len(CHILDREN[PARENTS[k]]) > 1:
            continue
        offset = C @ bvh.joints[mapped[k]].offset
        if np.linalg.norm(np.cross(offset, t_pose[k])) > 1e-6 * max(np.linalg.norm(offset), 1e-12) or offset @ t_pose[k] < 0:
            return False
    return True


def _frame_rate(frame_time: float) -> float:
    """Hz from a BVH frame time, snapped to a whole number when the file rounded it (.0083333 s)."""
    rate = 1.0 / frame_time
    return float(round(rate)) if abs(rate - round(rate)) < 1e-4 * rate else rate


def retarget_position_error(path: str | Path, *, joint_map: str | Path | Mapping | JointMap | None = None) -> np.ndarray:
    """(F, 21) metres: distance of each retargeted joint from its mapped joint or End Site in the file
    (from where it was placed, for an optional joint the file lacks)."""
    bvh = parse_bvh(path)
    jmap = choose_joint_map(bvh) if joint_map is None else load_joint_map(joint_map)
    clip = load_bvh(path, joint_map=jmap)
    C = axis_to_world(jmap.up_axis, jmap.forward_axis)
    metres = jmap.scale if jmap.scale is not None else _infer_scale(bvh, C[2])
    file_positions = mapped_tracks(bvh, jmap.resolve(bvh), C).positions @ C.T * metres
    return np.linalg.norm(clip.positions() - file_positions, axis=-1)
