"""Poses and motion of the synthetic performers, from the dataset configs.

A pose is written as joint -> ``[x, y, z]``: extrinsic Euler angles in degrees about the
parent frame's axes (rest: T-pose facing +Y, left towards -X, Z up); joints not named take
the dataset's ``base_pose``. ROM poses marked ``mirror`` become a ``left_`` and a ``right_``
class (the right one is the mirror image, :func:`mirror_local_rotations`). Ballet sequences
are cycles of keyframes, eased and slerped, travelling along an ellipse with optional turns
(pirouettes within a cycle) and a slow promenade (the facing turning steadily, so that a
sequence shows the dancer from every side, as a real capture would).
Feet are kept on the floor: the root height puts the lowest foot joint at its rest height.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import JOINT_INDEX, NUM_JOINTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics, mirror_local_rotations

_FOOT_JOINTS = [JOINT_INDEX[n] for n in ("left_foot", "right_foot", "left_toe", "right_toe")]


def pose_from_spec(joints: Mapping, base: Mapping | None = None, *, where: str = "pose") -> np.ndarray:
    """(21, 4) wxyz local rotations from joint -> [x, y, z] degrees (extrinsic), over ``base``."""
    q = np.tile(quat.IDENTITY, (NUM_JOINTS, 1))
    merged = {**dict(base or {}), **dict(joints)}
    for name, angles in merged.items():
        if name not in JOINT_INDEX:
            raise ValueError(f"{where}: unknown joint {name!r}")
        q[JOINT_INDEX[name]] = joint_rotation(list(angles), where=f"{where}, joint {name!r}")
    return q


def joint_rotation(spec: list, *, where: str) -> np.ndarray:
    """(4,) wxyz from ``[x, y, z]`` extrinsic degrees or steps ``["z -90", "x 50"]`` applied in order."""
    if len(spec) == 3 and all(isinstance(v, (int, float)) for v in spec):
        return quat.from_euler("xyz", np.asarray(spec, dtype=np.float64), degrees=True)
    q = quat.IDENTITY
    for step in spec:
        parts = str(step).split()
        if len(parts) != 2 or parts[0] not in ("x", "y", "z"):
            raise ValueError(f"{where}: expected [x, y, z] degrees or steps like 'z -90', got {spec}")
        try:
            degrees = float(parts[1])
        except ValueError:
            raise ValueError(f"{where}: {step!r} has no angle in degrees") from None
        axis = np.eye(3)["xyz".index(parts[0])]
        q = quat.multiply(quat.from_axis_angle(axis * np.deg2rad(degrees)), q)
    return q


def symmetric_spec(joints: Mapping) -> dict:
    """Copy every ``left_`` joint without a ``right_`` entry onto the right, mirrored."""
    out = dict(joints)
    for name, spec in dict(joints).items():
        if name.startswith("left_") and name.replace("left_", "right_", 1) not in out:
            out[name.replace("left_", "right_", 1)] = _mirrored_spec(list(spec))
    return out


def _mirrored_spec(spec: list) -> list:
    """Mirror through x -> -x: angles about y and z change sign, about x they stay."""
    if len(spec) == 3 and all(isinstance(v, (int, float)) for v in spec):
        return [spec[0], -spec[1], -spec[2]]
    steps = []
    for step in spec:
        axis, degrees = str(step).split()
        steps.append(f"{axis} {degrees}" if axis == "x" else f"{axis} {-float(degrees):g}")
    return steps


@dataclass(frozen=True)
class PoseClass:
    """A ROM pose class: its index, name and (21, 4) wxyz local rotations (root excluded)."""

    index: int
    name: str
    rotations: np.ndarray


def rom_pose_classes(dataset: DictConfig) -> list[PoseClass]:
    """The ROM classes in config order; a ``mirror`` pose gives ``left_<name>`` then ``right_<name>``."""
    classes: list[PoseClass] = []
    for spec in dataset.poses:
        q = pose_from_spec(spec.joints, dataset.base_pose, where=f"dataset.poses[{spec.name}]")
        if spec.get("mirror", False):
            classes.append(PoseClass(len(classes), f"left_{spec.name}", q))
            classes.append(PoseClass(len(classes), f"right_{spec.name}", mirror_local_rotations(q)))
        else:
            classes.append(PoseClass(len(classes), str(spec.name), q))
    return classes


def vary(rotations: np.ndarray, rng: np.random.Generator, sigma_deg: float) -> np.ndarray:
    """Each joint's rotation composed with a random rotation of about ``sigma_deg`` degrees."""
    noise = quat.from_axis_angle(rng.normal(0.0, np.deg2rad(sigma_deg), (len(rotations), 3)))
    return quat.multiply(rotations, noise)


def with_yaw(rotations: np.ndarray, yaw_rad: np.ndarray | float) -> np.ndarray:
    """(..., 21, 4) rotations turned about world +Z by ``yaw_rad`` (the root's rotation only)."""
    out = np.array(rotations, dtype=np.float64)
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    turn = quat.from_axis_angle(np.stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw], axis=-1))
    out[..., 0, :] = quat.multiply(turn, out[..., 0, :])
    return out


def grounded_roots(skeleton: Skeleton, rotations: np.ndarray, root_xy: np.ndarray) -> np.ndarray:
    """(F, 3) root positions at ``root_xy`` (F, 2) with the lowest foot joint at its rest height."""
    F = len(rotations)
    rest_pose = np.tile(quat.IDENTITY, (1, NUM_JOINTS, 1))
    rest = forward_kinematics(skeleton, rest_pose, skeleton.offsets[:1])[0][0]
    contact_z = rest[_FOOT_JOINTS, 2].min()
    roots = np.concatenate([root_xy, np.zeros((F, 1))], axis=1)
    positions = forward_kinematics(skeleton, rotations, roots)[0]
    roots[:, 2] = contact_z - positions[:, _FOOT_JOINTS, 2].min(axis=1)
    return roots


def _smoothstep(x: np.ndarray) -> np.ndarray:
    return x * x * (3 - 2 * x)


def keyframe_cycle(sequence: DictConfig, base: Mapping, phase: np.ndarray) -> np.ndarray:
    """(F, 21, 4) rotations at cycle phases in [0, 1): eased slerp between consecutive keyframes."""
    keys = sorted(sequence.keyframes, key=lambda k: float(k.phase))
    if not keys or float(keys[0].phase) != 0.0:
        raise ValueError(f"ballet sequence {sequence.name}: keyframes must start at phase 0")
    phases = np.array([float(k.phase) for k in keys] + [1.0])
    poses = []
    for k in keys:
        joints = symmetric_spec(k.joints) if k.get("symmetric", False) else k.joints
        poses.append(pose_from_spec(joints, base, where=f"ballet sequence {sequence.name}"))
    poses.append(poses[0])
    poses = np.stack(poses)
    segment = np.clip(np.searchsorted(phases, phase, side="right") - 1, 0, len(keys) - 1)
    local = (phase - phases[segment]) / (phases[segment + 1] - phases[segment])
    t = _smoothstep(np.clip(local, 0, 1))[:, None]
    return quat.slerp(poses[segment], poses[segment + 1], t)


def ballet_motion(
    sequence: DictConfig, base: Mapping, skeleton: Skeleton, frames: int, frame_rate: float, centre: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Procedural dance: (F, 21, 4) wxyz local rotations and (F, 3) root positions, metres."""
    time = np.arange(frames) / frame_rate
    cycle = time / float(sequence.cycle_s)
    phase = cycle % 1.0
    rotations = keyframe_cycle(sequence, base, phase)
    ax, ay = (float(v) for v in sequence.travel_m)
    omega = 2 * np.pi / float(sequence.travel_period_s)
    xy = centre[:2] + np.stack([ax * np.cos(omega * time), ay * np.sin(omega * time)], axis=1)
    velocity = np.stack([-ax * np.sin(omega * time), ay * np.cos(omega * time)], axis=1)
    moving = np.linalg.norm(velocity, axis=1) > 1e-9
    heading = np.where(moving, np.arctan2(velocity[:, 1], velocity[:, 0]) - np.pi / 2, 0.0)
    yaw = heading + np.deg2rad(float(sequence.facing_deg))
    promenade = float(sequence.get("facing_period_s", 0.0))  # seconds per full turn; the sign sets the direction
    if promenade:
        yaw = yaw + 2 * np.pi * time / promenade
    turns = float(sequence.get("turns_per_cycle", 0.0))
    if turns:
        start, end = (float(v) for v in sequence.turn_phases)
        within = _smoothstep(np.clip((phase - start) / (end - start), 0, 1))
        yaw = yaw + 2 * np.pi * turns * (np.floor(cycle) + within)
    rotations = with_yaw(rotations, yaw)
    return rotations, grounded_roots(skeleton, rotations, xy)
