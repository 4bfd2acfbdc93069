"""Writing a motion clip as a BVH file (:func:`save_bvh`).

Our hierarchy with our joint names, Y up / +Z forward (left towards +X), centimetres,
``Zrotation Xrotation Yrotation`` channels in degrees, and an End Site on each leaf, so Blender and
MotionBuilder open it; :func:`~mvvbench.skeleton.bvh_reader.load_bvh` reads it back as the same clip.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mvvbench.skeleton.bvh_file import UNITS_IN_METRES, axis_to_world
from mvvbench.skeleton.joints import CHILDREN, JOINT_NAMES, NUM_JOINTS
from mvvbench.skeleton.motion import MotionClip

# End Site of each leaf as a multiple of its incoming bone (head top, finger tips, toe tips).
_END_SITE_FRACTION = {"head": 2.0}
_DEFAULT_END_SITE_FRACTION = 0.5
_WRITE_ROTATION_ORDER = "ZXY"


def save_bvh(path: str | Path, clip: MotionClip) -> Path:
    """Write ``clip`` as a BVH file of our 21 joints: Y up, facing +Z, centimetres, ZXY Euler."""
    path = Path(path)
    C = axis_to_world("y", "z")
    to_file = C.T / UNITS_IN_METRES["cm"]
    offsets = clip.skeleton.offsets @ to_file.T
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
        for k in CHILDREN[j]:
            write(k, depth + 1)
        if not CHILDREN[j]:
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
        for k in CHILDREN[j]:
            visit(k)

    visit(0)
    return order
