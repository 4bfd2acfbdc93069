"""BVH motion files in and out, retargeted onto the 21-joint body.

Reading (:func:`load_bvh`) takes any hierarchy and channel order. A joint map (YAML under
``conf/bvh/``) says which of the file's joints stand for ours:

- ``joints``: our joint name -> where it is in the file: a file joint's name (``LeftToes``), the
  End Site of a file joint (``{end_site: LeftAnkle}``: the tip, turning with that joint), or a
  list of those, tried in order, the first the file has winning
  (``left_toe: [LeftToes, {end_site: LeftAnkle}]``). A file joint stands for one of ours at most.
- ``optional``: our joints the file may lack (not the hips, nor a joint with two or more
  children). Required joints are matched first, then optional ones. An optional joint that
  matches nothing is placed from its neighbours with the standard body's proportions
  (``Skeleton.standard``): between its parent and its child at the standard bone-length ratio
  (a spine missing between hips and chest), or, for a leaf (toes, head, hands), from its parent
  along our T-pose bone direction with the standard length for the file performer's height.
- ``up_axis`` and ``forward_axis``: the file's up and facing-at-rest directions (``y``, ``-z``).
- ``unit`` (``m``, ``cm``, ``mm``, ``inch``) or ``scale`` (metres per file unit); neither: inferred
  from the performer's rest height.

Joints of the file that no entry names are left out (they only bend the bones between mapped
joints, see Error below).

Axes. BVH files are usually Y up with the performer facing +Z (left towards +X); ours are
Z up, facing +Y, left towards -X. A file vector ``v`` becomes ``C @ v`` with the rows of
``C`` the file's (right, forward, up) directions, right = forward x up; a file rotation
``R`` becomes ``C R C^T``. For Y up / +Z forward, ``C = [[-1, 0, 0], [0, 0, 1], [0, 1, 0]]``.

Retargeting (when the file's hierarchy is not already ours), frame by frame, root first:
the global rotation of our joint j starts from the rotation of its mapped file joint
(both rest poses have identity global rotations, so no rest correction is needed); if j
has one child, the smallest extra rotation turns j's bone onto the file's world direction
from mapped(j) to mapped(child) (the file's twist is kept); if j branches (hips, chest),
the rotation is the least-squares fit (Kabsch) of its child bones onto the file's
directions, weighted by bone length, with the file joint's own axes as a weak prior for
degenerate cases. Leaves (head, hands, toes) take the file joint's rotation. Bone lengths
are the file's rest distances between mapped joints; chain bones point the way our T-pose
does (so identity rotations mean the same pose for every performer), bones out of a
branching joint keep the file's rest direction (pelvis and shoulder-girdle shape).
Error: joint positions reproduce the file's mapped joints exactly along rigid chains; they
deviate where the file has extra joints that bend between two mapped ones (CMU's
LowerBack between Hips and Spine), at the branching joints' least-squares residual:
on CMU 01_01 the mean joint error is 17 mm (max 40 mm), on 01_03 21 mm (max 65 mm), and on
assimp's Boxing_Toes (no extra joints) zero; :func:`retarget_position_error` measures it.

Writing (:func:`save_bvh`): our hierarchy with our joint names, Y up / +Z forward,
centimetres, ``Zrotation Xrotation Yrotation`` channels, so Blender and MotionBuilder open
it; reading it back gives the same clip.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from mvvbench.paths import CONF_DIR
from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import JOINT_NAMES, NUM_JOINTS, PARENTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics

UNITS_IN_METRES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "in": 0.0254}
# End Site of each leaf as a multiple of its incoming bone (head top, finger tips, toe tips).
_END_SITE_FRACTION = {"head": 2.0}
_DEFAULT_END_SITE_FRACTION = 0.5
_WRITE_ROTATION_ORDER = "ZXY"
_PLAUSIBLE_HEIGHT_M = (0.9, 2.5)


class BvhError(ValueError):
    """A BVH file that cannot be read or mapped; the message names the file."""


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


@dataclass(frozen=True)
class JointTarget:
    """Where one of our joints is in a file: the file joint ``joint``, or its End Site when ``end_site``."""

    joint: str
    end_site: bool = False

    def __str__(self) -> str:
        return f"{self.joint} (End Site)" if self.end_site else self.joint


@dataclass(frozen=True)
class JointMap:
    """How a BVH file's skeleton stands for ours (the format: module docstring).

    Attributes:
        joints: our joint name -> its candidate places in the file, first match wins; every
            joint not in ``optional`` has one or more.
        optional: our joints the file may lack (placed from their neighbours then).
        up_axis, forward_axis: the file's up and facing directions, e.g. ``"y"``, ``"-z"``.
        scale: metres per file unit, or None to infer it from the performer's height.
        name: where the map came from (for messages).
    """

    joints: dict[str, tuple[JointTarget, ...]]
    optional: frozenset[str] = frozenset()
    up_axis: str = "y"
    forward_axis: str = "z"
    scale: float | None = None
    name: str = "<inline>"

    def __post_init__(self) -> None:
        missing = [j for j in JOINT_NAMES if not self.joints.get(j) and j not in self.optional]
        unknown = [j for j in (*self.joints, *self.optional) if j not in JOINT_NAMES]
        if missing or unknown:
            raise BvhError(f"joint map {self.name}: missing our joints {missing}, unknown names {unknown}")
        unplaceable = [j for k, j in enumerate(JOINT_NAMES) if j in self.optional and (PARENTS[k] < 0 or len(_children(k)) > 1)]
        if unplaceable:
            raise BvhError(f"joint map {self.name}: {unplaceable} cannot be optional (the hips and branching joints must be in the file)")
        if any(t.end_site for t in self.joints.get(JOINT_NAMES[0], ())):
            raise BvhError(f"joint map {self.name}: {JOINT_NAMES[0]} must be a file joint, not an End Site")
        axis_to_world(self.up_axis, self.forward_axis)

    @classmethod
    def from_dict(cls, data: Mapping, *, name: str = "<inline>") -> JointMap:
        data = dict(data)
        if "joints" not in data:
            data = {"joints": data}
        scale = data.get("scale")
        unit = data.get("unit")
        if unit is not None:
            if unit not in UNITS_IN_METRES:
                raise BvhError(f"joint map {name}: unknown unit {unit!r}, expected one of {sorted(UNITS_IN_METRES)}")
            scale = UNITS_IN_METRES[unit] if scale is None else scale
        optional = data.get("optional") or []
        if isinstance(optional, str) or not all(isinstance(j, str) for j in optional):
            raise BvhError(f"joint map {name}: optional must be a list of our joint names, got {optional!r}")
        return cls(
            joints={str(k): _targets(v, name, str(k)) for k, v in dict(data["joints"]).items()},
            optional=frozenset(optional),
            up_axis=str(data.get("up_axis", "y")),
            forward_axis=str(data.get("forward_axis", "z")),
            scale=None if scale is None else float(scale),
            name=name,
        )

    def resolve(self, bvh: BvhFile) -> list[JointTarget | None]:
        """Per our joint (21, in our order), the first candidate the file has; None for an optional
        joint that matched nothing. Raises :class:`BvhError` naming what a required joint lacks."""
        chosen, lacking = self._match(bvh)
        if lacking:
            raise BvhError(f"{bvh.path}: joint map {self.name} names joints the file lacks: {lacking}")
        return chosen

    def _match(self, bvh: BvhFile) -> tuple[list[JointTarget | None], list[str]]:
        """The matched candidates (as :meth:`resolve`) and, per required joint left unmatched, ``"ours: candidates"``."""
        index = {name: i for i, name in enumerate(bvh.names)}

        def present(target: JointTarget) -> bool:
            i = index.get(target.joint)
            return i is not None and (not target.end_site or bvh.joints[i].end_site is not None)

        chosen: list[JointTarget | None] = [None] * NUM_JOINTS
        used: set[JointTarget] = set()
        lacking = []
        order = [j for j in JOINT_NAMES if j not in self.optional] + [j for j in JOINT_NAMES if j in self.optional]
        for name in order:
            candidates = self.joints.get(name, ())
            found = next((t for t in candidates if present(t) and t not in used), None)
            if found is None and name not in self.optional:
                lacking.append(f"{name}: {' | '.join(map(str, candidates))}")
            if found is not None:
                used.add(found)
                chosen[JOINT_NAMES.index(name)] = found
        return chosen, lacking


def _targets(entry: object, map_name: str, joint: str) -> tuple[JointTarget, ...]:
    """A map entry (a name, ``{end_site: name}``, or a list of those) -> its candidates."""
    items = entry if isinstance(entry, list | tuple) else [entry]
    targets = []
    for item in items:
        if isinstance(item, str):
            targets.append(JointTarget(item))
        elif isinstance(item, Mapping) and set(item) == {"end_site"} and isinstance(item["end_site"], str):
            targets.append(JointTarget(item["end_site"], end_site=True))
        else:
            raise BvhError(
                f"joint map {map_name}: entry {joint}: expected a file joint name, {{end_site: NAME}} or a list of those, got {item!r}"
            )
    return tuple(targets)


def joint_map_dir() -> Path:
    """``conf/bvh/``: the named joint maps."""
    return CONF_DIR / "bvh"


def load_joint_map(spec: str | Path | Mapping | JointMap) -> JointMap:
    """A joint map from a name under ``conf/bvh/`` (``"cmu"``), a YAML path, or a mapping."""
    if isinstance(spec, JointMap):
        return spec
    if isinstance(spec, Mapping):
        return JointMap.from_dict(spec)
    path = Path(spec)
    if not path.suffix:
        path = joint_map_dir() / f"{spec}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in joint_map_dir().glob("*.yaml"))
        raise BvhError(f"joint map {spec!s}: no such file {path} (named maps: {known})")
    with open(path) as f:
        return JointMap.from_dict(yaml.safe_load(f), name=str(path))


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


# ----------------------------------------------------------------------------- parsing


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
    if len(rows) < 2 or not lines[rows[0][0] - 1].strip().lower().startswith("frames:") \
            or not lines[rows[1][0] - 1].strip().lower().startswith("frame time:"):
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
        raise BvhError(f"{path}, line {wrong[1]}: frame {wrong[0]} holds {wrong[2]} values; the hierarchy has "
                       f"{n_channels} channels (one line per frame)")
    got = sum(len(row) for _, row in data)
    if got != frames * n_channels or wrong:
        where = (f"its last line, {wrong[1]}, holds {wrong[2]} values" if wrong else
                 f"the data ends at line {data[-1][0] if data else time_line} after {len(data)} of {frames} frames")
        raise BvhError(f"{path}: expected {frames} frames x {n_channels} channels = {frames * n_channels} values, "
                       f"got {got} ({where}: truncated file?)")
    try:
        motion = np.array([row for _, row in data], dtype=np.float64).reshape(frames, n_channels)
    except ValueError:
        line, tok = next((line, tok) for line, row in data for tok in row if not _is_number(tok))
        raise BvhError(f"{path}, line {line}: motion value {tok!r} is not a number") from None
    bad = np.argwhere(~np.isfinite(motion))
    if bad.size:
        frame, column = bad[0]
        joint, channel = _channel_at(joints, int(column))
        raise BvhError(f"{path}, line {data[frame][0]}: frame {frame}: {joint} {channel} is {motion[frame, column]}; "
                       f"motion values must be finite")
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


def _rest_positions(bvh: BvhFile) -> np.ndarray:
    """(J, 3) joint positions with all rotations zero and offsets as written, file units."""
    rest = np.zeros((len(bvh.joints), 3))
    for index, j in enumerate(bvh.joints):
        rest[index] = j.offset if j.parent < 0 else rest[j.parent] + j.offset
    return rest


# ----------------------------------------------------------------------------- reading


def _choose_joint_map(bvh: BvhFile) -> JointMap:
    if set(JOINT_NAMES) <= set(bvh.names):
        return load_joint_map("mvvbench")
    reasons = []
    for path in sorted(joint_map_dir().glob("*.yaml")):
        candidate = load_joint_map(path)
        lacking = candidate._match(bvh)[1]
        if not lacking:
            return candidate
        reasons.append(f"{path.stem} lacks {lacking[:3]}")
    raise BvhError(f"{bvh.path}: no joint map in {joint_map_dir()} fits its joints ({'; '.join(reasons)}); pass joint_map=")


@dataclass(frozen=True)
class _Tracks:
    """Our 21 joints as found in a file, file units and axes: ``rest`` (21, 3) positions with all
    rotations zero, ``positions`` (F, 21, 3), ``rotations`` 21 global Rotations of F frames, and
    ``targets`` (None where an optional joint was placed from its neighbours)."""

    rest: np.ndarray
    positions: np.ndarray
    rotations: list[Rotation]
    targets: list[JointTarget | None]


def _mapped_tracks(bvh: BvhFile, targets: list[JointTarget | None], C: np.ndarray) -> _Tracks:
    """File joints and End Sites as the map resolved them; the rest placed as the module docstring says."""
    index = {name: i for i, name in enumerate(bvh.names)}
    file_rest = _rest_positions(bvh)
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
    standard = Skeleton.standard(_rest_height(bvh, C[2]))  # file units: the standard body at the file's height
    lengths = standard.bone_lengths
    for j in (j for j in range(NUM_JOINTS) if targets[j] is None):  # parents before children
        parent, kids = PARENTS[j], _children(j)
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
    return _Tracks(rest, positions, rotations, targets)


def _rest_height(bvh: BvhFile, up: np.ndarray) -> float:
    """The performer's rest height along ``up`` (file units): joints and End Sites, all rotations zero."""
    rest = _rest_positions(bvh)
    tips = [rest[i] + j.end_site for i, j in enumerate(bvh.joints) if j.end_site is not None]
    points = np.concatenate([rest, np.array(tips).reshape(-1, 3)]) @ up
    return float(points.max() - points.min())


def _infer_scale(bvh: BvhFile, up: np.ndarray) -> float:
    height = _rest_height(bvh, up)
    for unit, metres in UNITS_IN_METRES.items():
        if _PLAUSIBLE_HEIGHT_M[0] <= height * metres <= _PLAUSIBLE_HEIGHT_M[1]:
            return metres
    raise BvhError(
        f"{bvh.path}: cannot infer the length unit (rest height {height:g} file units fits none of "
        f"{sorted(UNITS_IN_METRES)}); pass scale= or set unit/scale in the joint map"
    )


def load_bvh(
    path: str | Path, *, joint_map: str | Path | Mapping | JointMap | None = None, scale: float | None = None
) -> MotionClip:
    """Read a BVH file onto the 21-joint body (see the module docstring for the method).

    Args:
        path: the BVH file.
        joint_map: a map name under ``conf/bvh/`` (e.g. ``"cmu"``), a YAML path, a mapping or a
            :class:`JointMap`; None picks the first named map whose joints the file has.
        scale: metres per file unit; overrides the map's ``unit``/``scale`` and the inference.

    Returns:
        A :class:`MotionClip` in our world frame (Z up), metres, at the file's frame rate.
    """
    bvh = parse_bvh(path)
    jmap = _choose_joint_map(bvh) if joint_map is None else load_joint_map(joint_map)
    C = axis_to_world(jmap.up_axis, jmap.forward_axis)
    tracks = _mapped_tracks(bvh, jmap.resolve(bvh), C)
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
        skeleton = _retarget_skeleton(tracks.rest, hips_offset, C, metres)
        rotations = _retarget_rotations(skeleton, positions, global_ref)
    return MotionClip(skeleton, rotations, positions[:, 0], _frame_rate(bvh.frame_time))


def _is_our_hierarchy(bvh: BvhFile, mapped: list[int]) -> bool:
    """True when the file holds exactly our 21 joints with our parents (e.g. written by save_bvh)."""
    if len(bvh.joints) != NUM_JOINTS or len(set(mapped)) != NUM_JOINTS:
        return False
    return all((bvh.joints[m].parent == -1) if PARENTS[j] < 0 else bvh.joints[m].parent == mapped[PARENTS[j]]
               for j, m in enumerate(mapped))  # fmt: skip


def _chains_in_t_pose(bvh: BvhFile, mapped: list[int], C: np.ndarray) -> bool:
    """True when every chain bone of the file points the way our T-pose does (identity = same pose)."""
    t_pose = Skeleton.standard(1.0).offsets
    for k in range(1, NUM_JOINTS):
        if len(_children(PARENTS[k])) > 1:
            continue
        offset = C @ bvh.joints[mapped[k]].offset
        if np.linalg.norm(np.cross(offset, t_pose[k])) > 1e-6 * max(np.linalg.norm(offset), 1e-12) or offset @ t_pose[k] < 0:
            return False
    return True


def _frame_rate(frame_time: float) -> float:
    """Hz from a BVH frame time, snapped to a whole number when the file rounded it (.0083333 s)."""
    rate = 1.0 / frame_time
    return float(round(rate)) if abs(rate - round(rate)) < 1e-4 * rate else rate


def _children(j: int) -> list[int]:
    return [k for k in range(NUM_JOINTS) if PARENTS[k] == j]


def _retarget_skeleton(file_rest: np.ndarray, hips_offset: np.ndarray, C: np.ndarray, metres: float) -> Skeleton:
    """Our skeleton from the (21, 3) rest positions of the mapped joints and the hips' file offset (file units)."""
    rest = file_rest @ C.T * metres
    t_pose = Skeleton.standard(1.0).offsets
    directions = t_pose / np.maximum(np.linalg.norm(t_pose, axis=1, keepdims=True), 1e-12)
    offsets = np.zeros((NUM_JOINTS, 3))
    for k in range(1, NUM_JOINTS):
        j = PARENTS[k]
        vector = rest[k] - rest[j]
        offsets[k] = vector if len(_children(j)) > 1 else directions[k] * np.linalg.norm(vector)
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


def _retarget_rotations(skeleton: Skeleton, positions: np.ndarray, global_ref: list[Rotation]) -> np.ndarray:
    """(F, 21, 4) local rotations whose bones follow the file's world bone directions."""
    F = positions.shape[0]
    lengths = skeleton.bone_lengths
    glob: list[Rotation] = []
    for j in range(NUM_JOINTS):
        kids = [k for k in _children(j) if lengths[k] > 1e-9]
        targets = np.stack([positions[:, k] - positions[:, j] for k in kids], axis=1) if kids else np.zeros((F, 0, 3))
        target_norm = np.linalg.norm(targets, axis=-1)
        if kids and np.any(target_norm < 1e-9):
            kids = []  # a file bone of zero length gives no direction: fall back to the file's rotation
        if not kids:
            glob.append(global_ref[j])
        elif len(kids) == 1:
            bone = skeleton.offsets[kids[0]]
            swing = quat.minimal_rotation(global_ref[j].apply(bone), targets[:, 0])
            glob.append(Rotation.from_quat(swing, scalar_first=True) * global_ref[j])
        else:
            bones = skeleton.offsets[kids] / lengths[kids, None]
            prior = np.eye(3)
            unit_targets = targets / target_norm[..., None]
            prior_targets = np.stack([global_ref[j].apply(e).reshape(F, 3) for e in prior], axis=1)
            weights = np.concatenate([lengths[kids] / lengths[kids].sum(), np.full(3, 1e-3)])
            glob.append(_kabsch(np.concatenate([bones, prior]), np.concatenate([unit_targets, prior_targets], axis=1), weights))
    local = [glob[0]] + [glob[PARENTS[j]].inv() * glob[j] for j in range(1, NUM_JOINTS)]
    return np.stack([quat.canonical(r.as_quat(scalar_first=True)) for r in local], axis=1)


def retarget_position_error(path: str | Path, *, joint_map: str | Path | Mapping | JointMap | None = None) -> np.ndarray:
    """(F, 21) metres: distance of each retargeted joint from its mapped joint or End Site in the file
    (from where it was placed, for an optional joint the file lacks)."""
    bvh = parse_bvh(path)
    jmap = _choose_joint_map(bvh) if joint_map is None else load_joint_map(joint_map)
    clip = load_bvh(path, joint_map=jmap)
    C = axis_to_world(jmap.up_axis, jmap.forward_axis)
    metres = jmap.scale if jmap.scale is not None else _infer_scale(bvh, C[2])
    file_positions = _mapped_tracks(bvh, jmap.resolve(bvh), C).positions @ C.T * metres
    return np.linalg.norm(clip.positions() - file_positions, axis=-1)


# ----------------------------------------------------------------------------- writing


def save_bvh(path: str | Path, clip: MotionClip) -> Path:
    """Write ``clip`` as a BVH file of our 21 joints: Y up, facing +Z, centimetres, ZXY Euler."""
    path = Path(path)
    C = axis_to_world("y", "z")
    to_file = C.T / UNITS_IN_METRES["cm"]
    offsets = clip.skeleton.offsets @ to_file.T
    children = {j: _children(j) for j in range(NUM_JOINTS)}
    lines = ["HIERARCHY"]

    def fmt(v: np.ndarray) -> str:
        return " ".join(f"{x:.6f}" for x in v)

    def write(j: int, depth: int) -> None:
        pad = "\t" * depth
        keyword = "ROOT" if j == 0 else "JOINT"
        lines.append(f"{pad}{keyword} {JOINT_NAMES[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {fmt(offsets[j])}")
        rotation_channels = " ".join(f"{a}rotation" for a in _WRITE_ROTATION_ORDER)
        if j == 0:
            lines.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rotation_channels}")
        else:
            lines.append(f"{pad}\tCHANNELS 3 {rotation_channels}")
        for k in children[j]:
            write(k, depth + 1)
        if not children[j]:
            tip = offsets[j] * _END_SITE_FRACTION.get(JOINT_NAMES[j], _DEFAULT_END_SITE_FRACTION)
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {fmt(tip)}", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    write(0, 0)
    order = _depth_first_order()
    basis = Rotation.from_matrix(C)
    F = clip.frame_count
    columns = [clip.root_positions @ to_file.T]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock is harmless: angles round-trip via matrices
        for j in order:
            local = basis.inv() * Rotation.from_quat(clip.local_rotations[:, j], scalar_first=True) * basis
            columns.append(local.as_euler(_WRITE_ROTATION_ORDER, degrees=True))
    motion = np.concatenate(columns, axis=1) if F else np.zeros((0, 3 + 3 * NUM_JOINTS))
    lines += ["MOTION", f"Frames: {F}", f"Frame Time: {1.0 / clip.frame_rate:.9f}"]
    lines += [" ".join(f"{x:.6f}" for x in row) for row in motion]
    path.write_text("\n".join(lines) + "\n")
    return path


def _depth_first_order() -> list[int]:
    order: list[int] = []

    def visit(j: int) -> None:
        order.append(j)
        for k in _children(j):
            visit(k)

    visit(0)
    return order
