"""Crafted calibration and BVH files are refused with one error that names the file and where in
it (camera and field; line), never a raw cv2.error, SystemError or RecursionError."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mvvbench.capture.camera import Camera
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.importers.calibration import load_calibration, write_opencv
from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.bvh_file import BvhError, parse_bvh
from mvvbench.skeleton.bvh_reader import load_bvh
from mvvbench.skeleton.bvh_writer import save_bvh
from mvvbench.skeleton.joints import NUM_JOINTS, Skeleton
from mvvbench.skeleton.motion import MotionClip

NAN, INF = float("nan"), float("inf")
GOOD = {
    "name": "cam0",
    "width": 320,
    "height": 240,
    "K": [[500, 0, 160], [0, 500, 120], [0, 0, 1]],
    "dist": [0.0, 0.0, 0.0, 0.0, 0.0],
    "R": np.eye(3).tolist(),
    "t": [0.0, 0.0, 3.0],
}


def _json_calibration(tmp_path: Path, **change: object) -> Path:
    """A plain-JSON calibration of two cameras, the second one's fields replaced by ``change``."""
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({"cameras": [GOOD, {**GOOD, **change}]}))
    return path


# ----------------------------------------------------------------------------- calibration


def test_a_sound_calibration_imports(tmp_path):
    assert [camera.name for camera in load_calibration(_json_calibration(tmp_path))] == ["cam0", "cam1"]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"K": [[0, 0, 160], [0, 500, 120], [0, 0, 1]]}, "camera 1: K: focal length fx = 0 must be positive"),
        ({"K": [[500, 0, 160], [0, -500, 120], [0, 0, 1]]}, "camera 1: K: focal length fy = -500 must be positive"),
        ({"K": [[500, 0, NAN], [0, 500, 120], [0, 0, 1]]}, "camera 1: K holds a non-finite value (nan)"),
        ({"K": [[500, 0, 160], [0, 500, 120], [0, 0, 0]]}, "camera 1: K is not a camera matrix"),
        ({"dist": [0, INF, 0, 0, 0]}, "camera 1: dist holds a non-finite value (inf)"),
        ({"t": [0, NAN, 3]}, "camera 1: t holds a non-finite value (nan)"),
        ({"R": [[1, 0, 0], [0, 1, 0], [0, 0, NAN]]}, "camera 1: R holds a non-finite value (nan)"),
        ({"R": (2 * np.eye(3)).tolist()}, "camera 1: R is not a rotation"),
        ({"R": np.diag([1.0, 1.0, -1.0]).tolist()}, "camera 1: R is not a rotation"),
        ({"K": "identity"}, "camera 1: K: could not convert string to float"),
        ({"width": 0}, "camera 1: width = 0 must be a positive whole number of pixels"),
    ],
)
def test_non_finite_or_degenerate_cameras_are_refused_naming_camera_and_field(tmp_path, change, message):
    path = _json_calibration(tmp_path, **change)
    with pytest.raises(CaptureError) as caught:
        load_calibration(path)
    assert str(caught.value).startswith(f"{path}: {message}")


def test_an_opencv_calibration_with_nan_names_the_camera_map(tmp_path):
    camera = Camera("cam0", np.array(GOOD["K"], float), np.zeros(5), np.eye(3), np.array(GOOD["t"]), 320, 240)
    path = write_opencv(tmp_path / "calibration.yaml", [camera])
    path.write_text(path.read_text().replace("data: [ 0., 0., 3. ]", "data: [ 0., .nan, 3. ]"))
    with pytest.raises(CaptureError, match=r"calibration\.yaml: cam0: t holds a non-finite value \(nan\)"):
        load_calibration(path)


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("broken.yaml", "%YAML:1.0\n---\ncam0:\n  K: [1, 2\n  width: : 3\n", "OpenCV cannot parse this calibration: line "),
        ("indented.yaml", "cam0:\n  K: [1, 2\n  bad: : :\n", "OpenCV cannot parse this calibration: line 3"),
        ("list.json", "[1, 2, 3]", "calibration JSON must be an object"),
        ("wrapped.json", '[{"cameras": []}]', "calibration JSON must be an object"),
        ("cameras.json", '{"cameras": [1, 2]}', 'calibration JSON must be {"cameras": [{'),
        ("cameras_text.json", '{"cameras": "cam0"}', 'calibration JSON must be {"cameras": [{'),
    ],
)
def test_unparsable_calibrations_give_one_error_naming_the_file(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(CaptureError) as caught:
        load_calibration(path)
    assert str(caught.value).startswith(f"{path}: {message}")
    assert "\n" not in str(caught.value)


def test_a_qualisys_rotation_that_is_not_one_is_refused(tmp_path):
    path = tmp_path / "studio.qca.txt"
    rows = 'r11="1" r12="0" r13="0" r21="0" r22="1" r23="0" r31="0" r32="0" r33="0"'
    path.write_text(f"""<calibration><cameras><camera serial="9"><fov_video left="0" top="0" right="639" bottom="479"/>
        <transform x="0" y="0" z="3000" {rows}/>
        <intrinsic focalLengthU="64000" focalLengthV="64000" centerPointU="20480" centerPointV="15360"
         radialDistortion1="0" radialDistortion2="0" tangentalDistortion1="0" tangentalDistortion2="0"/>
        </camera></cameras></calibration>""")
    with pytest.raises(CaptureError, match=r"studio\.qca\.txt: Qualisys camera 9: transform r11\.\.r33 is not a rotation"):
        load_calibration(path)


def test_mvvbench_import_reports_a_bad_calibration_in_one_line(tmp_path):
    path = _json_calibration(tmp_path, K=[[0, 0, 160], [0, 500, 120], [0, 0, 1]])
    (tmp_path / "view").mkdir()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mvvbench.cli",
            "import",
            f"views=[{tmp_path / 'view'},{tmp_path / 'view'}]",
            f"calibration={path}",
            f"output={tmp_path / 'out.mcap'}",
            "frame_rate=25",
            "progress=false",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [f"mvvbench import: {path}: camera 1: K: focal length fx = 0 must be positive"]


# ----------------------------------------------------------------------------- BVH


@pytest.fixture
def bvh_lines(tmp_path) -> list[str]:
    """Our own 3-frame BVH (66 channels), as lines."""
    clip = MotionClip(Skeleton.standard(1.7), np.tile(quat.IDENTITY, (3, NUM_JOINTS, 1)), np.zeros((3, 3)), 25.0)
    return save_bvh(tmp_path / "good.bvh", clip).read_text().splitlines()


def _write(tmp_path: Path, lines: list[str], name: str = "crafted.bvh") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _motion_line(lines: list[str], frame: int) -> int:
    """Index in ``lines`` of the data line of ``frame`` (0-based; line numbers are this + 1)."""
    return lines.index("MOTION") + 3 + frame


def test_a_hierarchy_3000_joints_deep_parses_without_recursion(tmp_path):
    depth = 3000
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for j in range(1, depth):
        lines += [f"JOINT j{j}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}", *["}"] * depth]
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.04", " ".join(["0"] * (6 + 3 * (depth - 1)))]
    bvh = parse_bvh(_write(tmp_path, lines))
    assert len(bvh.joints) == depth and bvh.joints[-1].parent == depth - 2
    with pytest.raises(BvhError, match=r"crafted\.bvh: no joint map .* fits its joints"):
        load_bvh(bvh.path)  # refused as a body we cannot map, not by the recursion limit


def test_an_unclosed_hierarchy_names_its_last_line(tmp_path, bvh_lines):
    cut = bvh_lines[:12] + bvh_lines[bvh_lines.index("MOTION") :]
    with pytest.raises(BvhError, match=r"crafted\.bvh, line 12: hierarchy ends unexpectedly"):
        parse_bvh(_write(tmp_path, cut))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_motion_value_names_file_line_frame_and_channel(tmp_path, bvh_lines, value):
    at = _motion_line(bvh_lines, 1)
    values = bvh_lines[at].split()
    values[3] = value  # the hips' first rotation channel
    bvh_lines[at] = " ".join(values)
    with pytest.raises(BvhError, match=rf"crafted\.bvh, line {at + 1}: frame 1: hips Zrotation is {value}; motion values must be finite"):
        load_bvh(_write(tmp_path, bvh_lines))


def test_a_word_among_the_motion_values_names_its_line(tmp_path, bvh_lines):
    at = _motion_line(bvh_lines, 2)
    bvh_lines[at] = bvh_lines[at].replace(bvh_lines[at].split()[5], "x", 1)
    with pytest.raises(BvhError, match=rf"crafted\.bvh, line {at + 1}: motion value 'x' is not a number"):
        parse_bvh(_write(tmp_path, bvh_lines))


@pytest.mark.parametrize("frame_time", ["inf", "nan", "0", "-0.04"])
def test_a_frame_time_that_is_not_a_positive_finite_number_names_its_line(tmp_path, bvh_lines, frame_time):
    at = bvh_lines.index("MOTION") + 2
    bvh_lines[at] = f"Frame Time: {frame_time}"
    with pytest.raises(BvhError, match=rf"crafted\.bvh, line {at + 1}: frame time .* must be a positive, finite number of seconds"):
        parse_bvh(_write(tmp_path, bvh_lines))


@pytest.mark.parametrize("extra", [-1, 1])
def test_a_frame_with_the_wrong_channel_count_names_its_line(tmp_path, bvh_lines, extra):
    at = _motion_line(bvh_lines, 0)
    values = bvh_lines[at].split()
    bvh_lines[at] = " ".join(values[:-1] if extra < 0 else [*values, "0"])
    with pytest.raises(BvhError, match=rf"crafted\.bvh, line {at + 1}: frame 0 holds {66 + extra} values; the hierarchy has 66 channels"):
        parse_bvh(_write(tmp_path, bvh_lines))


def test_missing_frames_name_the_line_where_the_data_ends(tmp_path, bvh_lines):
    at = _motion_line(bvh_lines, 1)
    with pytest.raises(BvhError, match=rf"expected 3 frames x 66 channels .* data ends at line {at} after 1 of 3 frames"):
        parse_bvh(_write(tmp_path, bvh_lines[:at]))


def test_a_duplicate_joint_name_names_both_lines(tmp_path, bvh_lines):
    first = next(n for n, line in enumerate(bvh_lines) if line.strip() == "JOINT spine")
    second = next(n for n, line in enumerate(bvh_lines) if line.strip() == "JOINT chest")
    bvh_lines[second] = bvh_lines[second].replace("chest", "spine")
    with pytest.raises(BvhError, match=rf"line {second + 1}: joint name 'spine' again \(first at line {first + 1}\)"):
        parse_bvh(_write(tmp_path, bvh_lines))


def test_a_file_without_motion_names_its_last_line(tmp_path, bvh_lines):
    with pytest.raises(BvhError, match=r"crafted\.bvh, line 20: the file ends without a MOTION section"):
        parse_bvh(_write(tmp_path, bvh_lines[:20]))
