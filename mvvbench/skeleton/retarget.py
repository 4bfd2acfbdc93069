"""Retargeting a BVH file's motion onto the 21-joint body, once a joint map has resolved it.

Tracks (:func:`mapped_tracks`): our joints as the map found them in the file, file units and
axes. An optional joint the file lacks is placed from its neighbours with the standard body's
proportions (``Skeleton.standard``): between its parent and its child at the standard bone-length
ratio (a spine missing between hips and chest), or, for a leaf (toes, head, hands), from its
parent along our T-pose bone direction with the standard length for the file performer's height.

Skeleton (:func:`retarget_skeleton`): bone lengths are the file's rest distances between mapped
joints; chain bones point the way our T-pose does (so identity rotations mean the same pose for
every performer), bones out of a branching joint keep the file's rest direction (pelvis and
shoulder-girdle shape).

Rotations (:func:`retarget_rotations`), frame by frame, root first: the global rotation of our
joint j starts from the rotation of its mapped file joint (both rest poses have identity global
rotations, so no rest correction is needed); if j has one child, the smallest extra rotation turns
j's bone onto the file's world direction from mapped(j) to mapped(child) (the file's twist is
kept); if j branches (hips, chest), the rotation is the least-squares fit (Kabsch) of its child
bones onto the file's directions, weighted by bone length, with the file joint's own axes as a
weak prior for degenerate cases. Leaves (head, hands, toes) take the file joint's rotation.

Error: joint positions reproduce the file's mapped joints exactly along rigid chains; they
deviate where the file has extra joints that bend between two mapped ones (CMU's LowerBack
between Hips and Spine), by the branching joints' least-squares residual.
:func:`mvvbench.skeleton.bvh_reader.retarget_position_error` measures it per joint and frame;
``tests/test_skeleton_bvh.py`` bounds it on CMU 01_01 and checks assimp's Boxing_Toes (no extra
joints) retargets exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.bvh_file import BvhError, BvhFile, file_forward_kinematics, rest_height, rest_positions
from mvvbench.skeleton.bvh_joint_maps import JointTarget
from mvvbench.skeleton.joints import CHILDREN, JOINT_NAMES, NUM_JOINTS, PARENTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics


@dataclass(frozen=True)
class MappedTracks:
    """Our 21 joints as found in a file, file units and axes: ``rest`` (21, 3) positions with all
    rotations zero, ``positions`` (F, 21, 3), ``rotations`` 21 global Rotations of F frames, and
    ``targets`` (None where an optional joint was placed from its neighbours)."""

    rest: np.ndarray
    positions: np.ndarray
    rotations: list[Rotation]
    targets: list[JointTarget | None]


def mapped_tracks(bvh: BvhFile, targets: list[JointTarget | None], C: np.ndarray) -> MappedTracks:
    """File joints and End Sites as the map resolved them; optional joints the file lacks placed as the
    module docstring says. ``C``: (3, 3) file-to-world axes (:func:`~mvvbench.skeleton.bvh_file.axis_to_world`)."""
    index = {name: i for i, name in enumerate(bvh.names)}
    file_rest = rest_positions(bvh)
    file_positions, file_rotations = file_forward_kinematics(bvh)
    F = bvh.motion.shape[0]
    rest = np.zeros((NUM_JOINTS, 3))
    positions = np.zeros((F, NUM_JOINTS, 3))
    rotations: list[Rotation | None] = [None] * NUM_JOINTS
    for j, target in enumerate(targets):
        if target is None:
            continue
        i = index[target.joint]
        rest[j], positions[:, j], rotations[j] = file_rest[i], file_positions[:, i], file_rotations[i]
        if target.end_site:
            tip = bvh.joints[i].end_site
            rest[j] = file_rest[i] + tip
            positions[:, j] = file_positions[:, i] + file_rotations[i].apply(tip).reshape(F, 3)
    standard = Skeleton.standard(rest_height(bvh, C[2]))  # file units: the standard body at the file's height
    lengths = standard.bone_lengths
    for j in (j for j in range(NUM_JOINTS) if targets[j] is None):  # parents before children
        parent, kids = PARENTS[j], CHILDREN[j]
        if rotations[parent] is None:
            raise BvhError(f"{bvh.path}: optional {JOINT_NAMES[j]} and its parent {JOINT_NAMES[parent]} are both missing")
        if kids:
            child = kids[0]
            if targets[child] is None:
                raise BvhError(f"{bvh.path}: optional {JOINT_NAMES[j]} and its child {JOINT_NAMES[child]} are both missing")
            f = lengths[j] / (lengths[j] + lengths[child])
            rest[j] = rest[parent] + f * (rest[child] - rest[parent])
            positions[:, j] = positions[:, parent] + f * (positions[:, child] - positions[:, parent])
        else:
            offset = C.T @ standard.offsets[j]  # our T-pose bone, in the file's axes
            rest[j] = rest[parent] + offset
            positions[:, j] = positions[:, parent] + rotations[parent].apply(offset).reshape(F, 3)
        rotations[j] = rotations[parent]
    return MappedTracks(rest, positions, rotations, targets)


def retarget_skeleton(file_rest: np.ndarray, hips_offset: np.ndarray, C: np.ndarray, metres: float) -> Skeleton:
    """Our skeleton (metres) from the (21, 3) rest positions of the mapped joints and the hips' (3,) file
    offset, both in file units and axes; ``C`` (3, 3) file-to-world axes, ``metres`` per file unit."""
    rest = file_rest @ C.T * metres
    t_pose = Skeleton.standard(1.0).offsets
    directions = t_pose / np.maximum(np.linalg.norm(t_pose, axis=1, keepdims=True), 1e-12)
    offsets = np.zeros((NUM_JOINTS, 3))
    for k in range(1, NUM_JOINTS):
        j = PARENTS[k]
        vector = rest[k] - rest[j]
        offsets[k] = vector if len(CHILDREN[j]) > 1 else directions[k] * np.linalg.norm(vector)
    root_vector = C @ hips_offset * metres
    if root_vector[2] > 0:
        offsets[0] = (0.0, 0.0, root_vector[2])
    else:
        # hips height: the standard body's ratio of hips height to the drop from hips to the lowest joint
        rest_pose = np.tile(quat.IDENTITY, (1, NUM_JOINTS, 1))
        standard = Skeleton.standard(1.0)
        drop = -forward_kinematics(Skeleton(offsets), rest_pose, np.zeros((1, 3)))[0][..., 2].min()
        standard_drop = -forward_kinematics(standard, rest_pose, np.zeros((1, 3)))[0][..., 2].min()
        offsets[0] = (0.0, 0.0, drop * standard.offsets[0, 2] / standard_drop)
    return Skeleton(offsets)


def _kabsch(bones: np.ndarray, targets: np.ndarray, weights: np.ndarray) -> Rotation:
    """Per frame, the rotation R minimising sum_k w_k |R u_k - d_k|^2 for unit u (K, 3), d (F, K, 3)."""
    B = np.einsum("k,fki,kj->fij", weights, targets, bones)
    U, _, Vt = np.linalg.svd(B)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.zeros((len(B), 3, 3))
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    return Rotation.from_matrix(U @ D @ Vt)


def joint_global_rotation(skeleton: Skeleton, positions: np.ndarray, joint: int, reference: Rotation) -> Rotation:
    """Per frame, the global rotation of ``joint`` whose bones point along ``positions`` (F, 21, 3)
    world metres: the smallest turn of ``reference`` (F frames) taking its one bone onto its child's
    direction, a least-squares fit with a weak pull to ``reference`` where it branches, or
    ``reference`` itself for a leaf (or a child at zero distance, which gives no direction)."""
    F = positions.shape[0]
    lengths = skeleton.bone_lengths
    kids = [k for k in CHILDREN[joint] if lengths[k] > 1e-9]
    targets = np.stack([positions[:, k] - positions[:, joint] for k in kids], axis=1) if kids else np.zeros((F, 0, 3))
    target_norm = np.linalg.norm(targets, axis=-1)
    if not kids or np.any(target_norm < 1e-9):
        return reference
    if len(kids) == 1:
        bone = skeleton.offsets[kids[0]]
        swing = quat.minimal_rotation(reference.apply(bone), targets[:, 0])
        return Rotation.from_quat(swing, scalar_first=True) * reference
    bones = skeleton.offsets[kids] / lengths[kids, None]
    prior = np.eye(3)
    unit_targets = targets / target_norm[..., None]
    prior_targets = np.stack([reference.apply(e).reshape(F, 3) for e in prior], axis=1)
    weights = np.concatenate([lengths[kids] / lengths[kids].sum(), np.full(3, 1e-3)])
    return _kabsch(np.concatenate([bones, prior]), np.concatenate([unit_targets, prior_targets], axis=1), weights)


def local_rotations(glob: list[Rotation]) -> np.ndarray:
    """(F, 21, 4) canonical wxyz local rotations of per-joint global rotations (F frames each)."""
    local = [glob[0]] + [glob[PARENTS[j]].inv() * glob[j] for j in range(1, NUM_JOINTS)]
    return np.stack([quat.canonical(r.as_quat(scalar_first=True)) for r in local], axis=1)


def retarget_rotations(skeleton: Skeleton, positions: np.ndarray, global_ref: list[Rotation]) -> np.ndarray:
    """(F, 21, 4) wxyz local rotations whose bones follow the file's world bone directions.

    ``positions``: (F, 21, 3) mapped joints, world frame, metres; ``global_ref``: per joint, the
    mapped file joint's global rotation (F frames) in world axes.
    """
    return local_rotations([joint_global_rotation(skeleton, positions, j, global_ref[j]) for j in range(NUM_JOINTS)])
