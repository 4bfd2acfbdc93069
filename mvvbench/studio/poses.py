"""Poses and motion of the synthetic performers, from the dataset configs.

A pose is written as joint -> ``[x, y, z]``: extrinsic Euler angles in degrees about the
parent frame's axes (rest: T-pose facing +Y, left towards -X, Z up); joints not named take
the dataset's ``base_pose``. ROM poses marked ``mirror`` become a ``left_`` and a ``right_``
class (the right one's template is the mirror image, :func:`mirror_local_rotations`); with
``twins: natural`` each performer holds each side her own way (:func:`performer_pose_classes`).
Ballet sequences are phrases of moves from a shared vocabulary (``dataset.moves``), each move a
cycle of keyframes, eased and slerped, from and back to the base pose; a sequence plays its
phrase in a loop, each entry at its own tempo and facing, travelling along an ellipse with an
optional promenade (the facing turning steadily) and the moves' pirouettes.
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
    """A ROM pose class: its index, name and (21, 4) wxyz local rotations (root excluded).

    ``pose`` names its spec in ``dataset.poses`` and ``side`` is ``"left"`` or ``"right"`` for the
    two classes of a mirrored pose, None for the others.
    """

    index: int
    name: str
    rotations: np.ndarray
    pose: str = ""
    side: str | None = None


def rom_pose_classes(dataset: DictConfig) -> list[PoseClass]:
    """The ROM class templates in config order; a ``mirror`` pose gives ``left_<name>`` then ``right_<name>``,
    the right one the exact mirror image of the left."""
    classes: list[PoseClass] = []
    for spec in dataset.poses:
        name = str(spec.name)
        q = pose_from_spec(spec.joints, dataset.base_pose, where=f"dataset.poses[{name}]")
        if spec.get("mirror", False):
            classes.append(PoseClass(len(classes), f"left_{name}", q, name, "left"))
            classes.append(PoseClass(len(classes), f"right_{name}", mirror_local_rotations(q), name, "right"))
        else:
            classes.append(PoseClass(len(classes), name, q, name))
    return classes


def dominant_side_styles(classes: list[PoseClass], rng: np.random.Generator, sigma_deg: float) -> dict[str, np.ndarray]:
    """How the dominant side holds each mirrored pose differently, shared by the population.

    Returns pose name -> (21, 4) wxyz rotations of about ``sigma_deg`` degrees per joint (the
    root's the identity: the facing is drawn apart), to compose onto the right class of a
    right-handed performer (mirrored, onto the left class of a left-handed one). Drawn once per
    dataset: it is what most performers' left and right have systematically unlike, which a
    descriptor blind to mirror images can learn across performers.
    """
    styles = {}
    for c in classes:
        if c.side == "right":
            styles[c.pose] = np.tile(quat.IDENTITY, (len(c.rotations), 1))
            styles[c.pose][1:] = vary(styles[c.pose][1:], rng, sigma_deg)
    return styles


def performer_pose_classes(
    classes: list[PoseClass],
    rng: np.random.Generator,
    *,
    habit_deg: float,
    dominant: str,
    styles: Mapping[str, np.ndarray],
) -> list[PoseClass]:
    """One performer's own way of holding the mirrored poses, left and right each its own.

    Args:
        classes: the templates (:func:`rom_pose_classes`).
        rng: this performer's generator; each side of each mirrored pose draws a habit of about
            ``habit_deg`` degrees per joint but the root (:func:`vary`), fixed for all her repetitions.
        dominant: ``"left"`` or ``"right"``, her dominant side, which also takes ``styles``
            (:func:`dominant_side_styles`, mirrored for a left-handed performer).

    Returns:
        The classes in the same order; the non-mirrored ones unchanged.
    """
    if dominant not in ("left", "right"):
        raise ValueError(f"dominant side must be 'left' or 'right', got {dominant!r}")
    out = []
    for c in classes:
        if c.side is None:
            out.append(c)
            continue
        q = c.rotations.copy()
        q[1:] = vary(c.rotations[1:], rng, habit_deg)
        if c.side == dominant:
            style = styles[c.pose]
            q = quat.multiply(q, style if dominant == "right" else mirror_local_rotations(style))
        out.append(PoseClass(c.index, c.name, q, c.pose, c.side))
    return out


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


def keyframe_cycle(move: DictConfig, base: Mapping, phase: np.ndarray, *, where: str) -> np.ndarray:
    """(F, 21, 4) rotations at cycle phases in [0, 1): eased slerp between consecutive keyframes,
    the last one back to the first (phase 0) at phase 1."""
    keys = sorted(move.keyframes, key=lambda k: float(k.phase))
    if not keys or float(keys[0].phase) != 0.0:
        raise ValueError(f"{where}: keyframes must start at phase 0")
    phases = np.array([float(k.phase) for k in keys] + [1.0])
    if np.any(np.diff(phases) <= 0):
        raise ValueError(f"{where}: keyframe phases must be distinct and below 1, got {phases[:-1].tolist()}")
    poses = []
    for k in keys:
        joints = symmetric_spec(k.joints) if k.get("symmetric", False) else k.joints
        poses.append(pose_from_spec(joints, base, where=where))
    poses.append(poses[0])
    poses = np.stack(poses)
    segment = np.clip(np.searchsorted(phases, phase, side="right") - 1, 0, len(keys) - 1)
    local = (phase - phases[segment]) / (phases[segment + 1] - phases[segment])
    t = _smoothstep(np.clip(local, 0, 1))[:, None]
    return quat.slerp(poses[segment], poses[segment + 1], t)


@dataclass(frozen=True)
class PhraseEntry:
    """One move of a Ballet sequence's phrase, as that sequence dances it.

    Attributes:
        move: its name in ``dataset.moves``.
        duration_s: the move's ``duration_s`` over the entry's ``tempo``, seconds.
        facing_deg: the direction faced during it, degrees counter-clockwise (seen from above)
            from the sequence's own facing.
        turns: whole turns (pirouettes, signed: + counter-clockwise) between ``turn_phases``.
        turn_phases: (start, end) phases of the turns within the move.
    """

    move: str
    duration_s: float
    facing_deg: float
    turns: float
    turn_phases: tuple[float, float]


# The dancer turns to an entry's facing during the first quarter of it, on her way out of the base pose.
_FACING_EASE = 0.25


def ballet_phrase(sequence: DictConfig, moves: DictConfig) -> list[PhraseEntry]:
    """The entries of ``sequence.moves`` (``move``, optional ``tempo`` 1 and ``facing_deg`` 0), checked
    against the vocabulary ``moves`` (name -> ``duration_s``, ``keyframes``, optional ``turns``)."""
    where = f"ballet sequence {sequence.name}"
    if not sequence.get("moves"):
        raise ValueError(f"{where}: needs a list of moves, e.g. [{{move: demi_plie}}]")
    entries = []
    for k, entry in enumerate(sequence.moves):
        name = str(entry.move)
        if name not in moves:
            raise ValueError(f"{where}, move {k}: unknown move {name!r}, expected one of {sorted(moves)}")
        move = moves[name]
        tempo, duration = float(entry.get("tempo", 1.0)), float(move.duration_s)
        if not (tempo > 0 and duration > 0):
            raise ValueError(f"{where}, move {k} ({name}): duration_s and tempo must be positive, got {duration} and {tempo}")
        turns = float(move.get("turns", 0.0))
        phases = (0.0, 1.0)
        if turns:
            phases = tuple(float(v) for v in move.turn_phases)
            if not (len(phases) == 2 and 0 <= phases[0] < phases[1] <= 1):
                raise ValueError(f"ballet move {name}: turn_phases must be [start, end] within [0, 1], got {list(phases)}")
        entries.append(PhraseEntry(name, duration / tempo, float(entry.get("facing_deg", 0.0)), turns, phases))
    return entries


def ballet_motion(
    sequence: DictConfig, moves: DictConfig, base: Mapping, skeleton: Skeleton, frames: int, frame_rate: float, centre: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Procedural dance: (F, 21, 4) wxyz local rotations and (F, 3) root positions, metres.

    The sequence loops its phrase (:func:`ballet_phrase`) from time 0; ``moves`` is the vocabulary.
    """
    entries = ballet_phrase(sequence, moves)
    time = np.arange(frames) / frame_rate
    durations = np.array([e.duration_s for e in entries])
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    loop, within = np.divmod(time, starts[-1])
    index = np.clip(np.searchsorted(starts, within, side="right") - 1, 0, len(entries) - 1)
    phase = np.clip((within - starts[index]) / durations[index], 0.0, 1.0)

    rotations = np.empty((frames, NUM_JOINTS, 4))
    turned = np.zeros(frames)  # whole turns of the pirouettes so far
    turns = np.array([e.turns for e in entries])
    turns_before = np.concatenate([[0.0], np.cumsum(turns)])
    for k, entry in enumerate(entries):
        at = index == k
        rotations[at] = keyframe_cycle(moves[entry.move], base, phase[at], where=f"ballet move {entry.move}")
        start, end = entry.turn_phases
        turned[at] = turns_before[k] + entry.turns * _smoothstep(np.clip((phase[at] - start) / (end - start), 0, 1))
    turned += loop * turns_before[-1]

    facing = np.deg2rad([e.facing_deg for e in entries])
    previous = np.where(index > 0, facing[index - 1], np.where(loop > 0, facing[-1], facing[0]))
    ease = _smoothstep(np.clip(phase / _FACING_EASE, 0, 1))
    entry_facing = previous + (facing[index] - previous) * ease

    ax, ay = (float(v) for v in sequence.travel_m)
    omega = 2 * np.pi / float(sequence.travel_period_s)
    xy = centre[:2] + np.stack([ax * np.cos(omega * time), ay * np.sin(omega * time)], axis=1)
    velocity = np.stack([-ax * np.sin(omega * time), ay * np.cos(omega * time)], axis=1)
    moving = np.linalg.norm(velocity, axis=1) > 1e-9
    heading = np.where(moving, np.arctan2(velocity[:, 1], velocity[:, 0]) - np.pi / 2, 0.0)
    yaw = heading + np.deg2rad(float(sequence.facing_deg)) + entry_facing + 2 * np.pi * turned
    promenade = float(sequence.get("facing_period_s", 0.0))  # seconds per full turn; the sign sets the direction
    if promenade:
        yaw = yaw + 2 * np.pi * time / promenade
    rotations = with_yaw(rotations, yaw)
    return rotations, grounded_roots(skeleton, rotations, xy)
