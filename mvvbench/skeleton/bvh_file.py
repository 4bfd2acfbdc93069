"""A BVH file as written: its units and axes, parsing, and its own kinematics.

Parsed joints, motion and kinematics are in the file's units and axes. Units:
:data:`UNITS_IN_METRES` (metres per file unit). Axes: BVH files are usually Y up with the
performer facing +Z (left towards +X); ours are Z up, facing +Y, left towards -X. A file vector
``v`` becomes ``C @ v`` with the rows of ``C`` (:func:`axis_to_world`) the file's (right, forward,
up) directions, right = forward x up; a file rotation ``R`` becomes ``C R C^T``. For Y up / +Z
forward, ``C = [[-1, 0, 0], [0, 0, 1], [0, 1, 0]]``. Rotation channels are intrinsic Euler angles
in degrees, in the file's channel order; position channels replace the joint's offset.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

UNITS_IN_METRES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "in": 0.0254}


class BvhError(ValueError):
    """A BVH file that cannot be read or mapped; the message names the file."""


def axis_to_world(up_axis: str, forward_axis: str) -> np.ndarray:
    """(3, 3) ``C`` taking file vectors to ours (Z up, facing +Y, left -X): rows right, forward, up."""

    def unit(axis: str) -> np.ndarray:
        a = axis.strip().lower()
        sign = -1.0 if a.startswith("-") else 1.0
        letter = a.lstrip("+-")
        if letter not in ("x", "y", "z"):
            raise BvhError(f"axis must be one of x, y, z with an optional sign, got {axis!r}")
        return sign * np.eye(3)["xyz".index(letter)]

    up, forward = unit(up_axis), unit(forward_axis)
    if abs(up @ forward) > 0:
        raise BvhError(f"up axis {up_axis!r} and forward axis {forward_axis!r} must differ")
    right = np.cross(forward, up)
    return np.stack([right, forward, up])


@dataclass
class BvhJoint:
    """One joint of a parsed file: offset (3,) and channel names in file order, file units."""

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    end_site: np.ndarray | None = None


@dataclass
class BvhFile:
    """A parsed BVH file: joints (parents first), ``frame_time`` seconds, ``motion`` (F, channels)."""

    path: Path
    joints: list[BvhJoint]
    frame_time: float
    motion: np.ndarray

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]


_CHANNELS = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}


def parse_bvh(path: str | Path) -> BvhFile:
    """Parse a BVH file of any hierarchy and channel order; raises :class:`BvhError` naming the file
    and, where the fault is on one, the line. The hierarchy is read with an explicit stack, so any
    nesting depth parses."""
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise BvhError(f"{path}: cannot read BVH file: {e}") from e
    lines = text.splitlines()
    motion_at = next((n for n, line in enumerate(lines) if line.split()[:1] == ["MOTION"]), None)
    if motion_at is None:
        raise BvhError(f"{path}, line {len(lines)}: the file ends without a MOTION section (not a BVH file, or truncated)")
    joints = _parse_hierarchy(path, [(tok, n + 1) for n, line in enumerate(lines[:motion_at]) for tok in line.split()])
    frame_time, motion = _parse_motion(path, joints, lines, motion_at)
    return BvhFile(path, joints, frame_time, motion)


def _parse_hierarchy(path: Path, tokens: list[tuple[str, int]]) -> list[BvhJoint]:
    """The joints of the HIERARCHY section, parents first, from its ``(token, line number)`` pairs."""
    if not tokens or tokens[0][0].upper() != "HIERARCHY":
        raise BvhError(f"{path}, line {tokens[0][1] if tokens else 1}: expected HIERARCHY at the start of the file")
    joints: list[BvhJoint] = []
    name_lines: list[int] = []  # where each joint's name is
    pos = 1

    def take(expected: str | None = None) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(tokens):
            line = tokens[-1][1]
            raise BvhError(f"{path}, line {line}: hierarchy ends unexpectedly" + (f" (expected {expected!r})" if expected else ""))
        tok, line = tokens[pos]
        pos += 1
        if expected is not None and tok.upper() != expected.upper():
            raise BvhError(f"{path}, line {line}: expected {expected!r}, got {tok!r}")
        return tok, line

    def numbers(count: int) -> np.ndarray:
        values = []
        for _ in range(count):
            tok, line = take()
            try:
                value = float(tok)
            except ValueError:
                raise BvhError(f"{path}, line {line}: expected a number, got {tok!r}") from None
            if not np.isfinite(value):
                raise BvhError(f"{path}, line {line}: expected a finite number, got {tok!r}")
            values.append(value)
        return np.array(values)

    def open_joint(parent: int) -> int:
        name, line = take()
        name_lines.append(line)
        take("{")
        take("OFFSET")
        joints.append(BvhJoint(name, parent, numbers(3)))
        return len(joints) - 1

    take("ROOT")
    open_joints = [open_joint(-1)]  # the joints whose closing brace is still to come, innermost last
    while open_joints:
        index = open_joints[-1]
        name = joints[index].name
        tok, line = take()
        key = tok.upper()
        if key == "CHANNELS":
            count_tok, _ = take()
            if not count_tok.isdigit():
                raise BvhError(f"{path}, line {line}: expected a channel count, got {count_tok!r}")
            channels = [take()[0] for _ in range(int(count_tok))]
            bad = [c for c in channels if c.lower() not in _CHANNELS]
            if bad:
                raise BvhError(f"{path}, line {line}: unknown channels {bad} of joint {name!r}")
            joints[index].channels = channels
        elif key == "JOINT":
            open_joints.append(open_joint(index))
        elif key == "END":
            take("Site")
            take("{")
            take("OFFSET")
            joints[index].end_site = numbers(3)
            take("}")
        elif key == "}":
            open_joints.pop()
        else:
            raise BvhError(f"{path}, line {line}: unexpected {tok!r} in joint {name!r}")
    if pos != len(tokens):
        raise BvhError(f"{path}, line {tokens[pos][1]}: unexpected {tokens[pos][0]!r} after the hierarchy")
    first: dict[str, int] = {}
    for joint, line in zip(joints, name_lines, strict=True):
        if joint.name in first:
            raise BvhError(f"{path}, line {line}: joint name {joint.name!r} again (first at line {first[joint.name]})")
        first[joint.name] = line
    return joints


def _parse_motion(path: Path, joints: list[BvhJoint], lines: list[str], motion_at: int) -> tuple[float, np.ndarray]:
    """``(frame_time, motion (F, channels))`` of the MOTION section, which starts at ``lines[motion_at]``:
    ``Frames: N``, ``Frame Time: T`` (seconds, finite, > 0), then one line of finite numbers per frame."""
    rows = [(n + 1, line.split()) for n, line in enumerate(lines) if n > motion_at and line.strip()]
    if (
        len(rows) < 2
        or not lines[rows[0][0] - 1].strip().lower().startswith("frames:")
        or not lines[rows[1][0] - 1].strip().lower().startswith("frame time:")
    ):
        raise BvhError(f"{path}, line {motion_at + 1}: MOTION must start with 'Frames: N' and 'Frame Time: T'")
    (frames_line, _), (time_line, _) = rows[:2]
    try:
        frames = int(lines[frames_line - 1].split(":", 1)[1])
    except ValueError:
        raise BvhError(f"{path}, line {frames_line}: cannot read the frame count in {lines[frames_line - 1].strip()!r}") from None
    try:
        frame_time = float(lines[time_line - 1].split(":", 1)[1])
    except ValueError:
        raise BvhError(f"{path}, line {time_line}: cannot read the frame time in {lines[time_line - 1].strip()!r}") from None
    if frames < 0:
        raise BvhError(f"{path}, line {frames_line}: frame count {frames} must not be negative")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise BvhError(f"{path}, line {time_line}: frame time {frame_time} must be a positive, finite number of seconds")
    n_channels = sum(len(j.channels) for j in joints)
    data = rows[2:]
    if len(data) > frames and n_channels and all(len(row) == n_channels for _, row in data):
        # an off-by-one frame count is common in exported files: keep the frames the header declares
        warnings.warn(f"{path}: header declares {frames} frames, data holds {len(data)}; reading {frames}")
        data = data[:frames]
    wrong = next(((frame, line, len(row)) for frame, (line, row) in enumerate(data) if len(row) != n_channels), None)
    if wrong and wrong[0] < len(data) - 1:
        raise BvhError(
            f"{path}, line {wrong[1]}: frame {wrong[0]} holds {wrong[2]} values; the hierarchy has "
            f"{n_channels} channels (one line per frame)"
        )
    got = sum(len(row) for _, row in data)
    if got != frames * n_channels or wrong:
        where = (
            f"its last line, {wrong[1]}, holds {wrong[2]} values"
            if wrong
            else f"the data ends at line {data[-1][0] if data else time_line} after {len(data)} of {frames} frames"
        )
        raise BvhError(
            f"{path}: expected {frames} frames x {n_channels} channels = {frames * n_channels} values, got {got} ({where}: truncated file?)"
        )
    try:
        motion = np.array([row for _, row in data], dtype=np.float64).reshape(frames, n_channels)
    except ValueError:
        line, tok = next((line, tok) for line, row in data for tok in row if not _is_number(tok))
        raise BvhError(f"{path}, line {line}: motion value {tok!r} is not a number") from None
    bad = np.argwhere(~np.isfinite(motion))
    if bad.size:
        frame, column = bad[0]
        joint, channel = _channel_at(joints, int(column))
        raise BvhError(
            f"{path}, line {data[frame][0]}: frame {frame}: {joint} {channel} is {motion[frame, column]}; motion values must be finite"
        )
    return frame_time, motion


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _channel_at(joints: list[BvhJoint], column: int) -> tuple[str, str]:
    """``(joint name, channel name)`` of motion column ``column``."""
    for joint in joints:
        if column < len(joint.channels):
            return joint.name, joint.channels[column]
        column -= len(joint.channels)
    raise IndexError(column)


def file_forward_kinematics(bvh: BvhFile) -> tuple[np.ndarray, list[Rotation]]:
    """Global positions (F, J, 3) in file units and axes, and per-joint global rotations (F)."""
    F = bvh.motion.shape[0]
    column = 0
    positions = np.zeros((F, len(bvh.joints), 3))
    rotations: list[Rotation] = []
    for index, j in enumerate(bvh.joints):
        translation = np.broadcast_to(j.offset, (F, 3)).copy()
        axes, angle_columns = "", []
        for c, channel in enumerate(j.channels):
            kind, axis = channel[1:].lower(), "xyz".index(channel[0].lower())
            if kind == "position":
                translation[:, axis] = bvh.motion[:, column + c]
            else:
                axes += channel[0].upper()
                angle_columns.append(column + c)
        column += len(j.channels)
        if axes:
            local = Rotation.from_euler(axes, bvh.motion[:, angle_columns], degrees=True)
        else:
            local = Rotation.identity(F)
        if j.parent < 0:
            positions[:, index] = translation
            rotations.append(local)
        else:
            parent = rotations[j.parent]
            positions[:, index] = positions[:, j.parent] + parent.apply(translation)
            rotations.append(parent * local)
    return positions, rotations


def rest_positions(bvh: BvhFile) -> np.ndarray:
    """(J, 3) joint positions with all rotations zero and offsets as written, file units."""
    rest = np.zeros((len(bvh.joints), 3))
    for index, j in enumerate(bvh.joints):
        rest[index] = j.offset if j.parent < 0 else rest[j.parent] + j.offset
    return rest


def rest_height(bvh: BvhFile, up: np.ndarray) -> float:
    """The performer's rest height along ``up`` (file units): joints and End Sites, all rotations zero."""
    rest = rest_positions(bvh)
    tips = [rest[i] + j.end_site for i, j in enumerate(bvh.joints) if j.end_site is not None]
    points = np.concatenate([rest, np.array(tips).reshape(-1, 3)]) @ up
    return float(points.max() - points.min())
