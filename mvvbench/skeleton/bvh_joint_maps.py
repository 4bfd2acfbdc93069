"""BVH joint maps: which of a file's joints stand for our 21 (YAML under ``conf/bvh/``).

A map has these keys:

- ``joints``: our joint name -> where it is in the file: a file joint's name (``LeftToes``), the
  End Site of a file joint (``{end_site: LeftAnkle}``: the tip, turning with that joint), or a
  list of those, tried in order, the first the file has winning
  (``left_toe: [LeftToes, {end_site: LeftAnkle}]``). A file joint stands for one of ours at most.
- ``optional``: our joints the file may lack (not the hips, nor a joint with two or more
  children). Required joints are matched first, then optional ones. An optional joint that
  matches nothing is placed from its neighbours (:func:`mvvbench.skeleton.retarget.mapped_tracks`).
- ``up_axis`` and ``forward_axis``: the file's up and facing-at-rest directions (``y``, ``-z``;
  :func:`mvvbench.skeleton.bvh_file.axis_to_world`).
- ``unit`` (``m``, ``cm``, ``mm``, ``inch``) or ``scale`` (metres per file unit); neither: inferred
  from the performer's rest height.

Joints of the file that no entry names are left out (they only bend the bones between mapped
joints; :mod:`mvvbench.skeleton.retarget` says what that costs).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from mvvbench.base.paths import CONF_DIR
from mvvbench.skeleton.bvh_file import UNITS_IN_METRES, BvhError, BvhFile, axis_to_world
from mvvbench.skeleton.joints import CHILDREN, JOINT_NAMES, NUM_JOINTS, PARENTS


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
        unplaceable = [j for k, j in enumerate(JOINT_NAMES) if j in self.optional and (PARENTS[k] < 0 or len(CHILDREN[k]) > 1)]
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


def choose_joint_map(bvh: BvhFile) -> JointMap:
    """``mvvbench`` for a file with our joint names, else the first named map whose joints the file has."""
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
