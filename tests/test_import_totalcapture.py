"""TotalCapture into the capture format: its files written to the published layout by a fixture (a
few frames, 64x48 videos), imported with `mvvbench import-dataset totalcapture ROOT output=DIR`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from config_support import compose_config
from scipy.spatial.transform import Rotation
from support.dataset_layouts import TC_FPS, write_totalcapture

from mvvbench import cli as mvvbench_cli
from mvvbench.capture import CaptureError, open_capture
from mvvbench.capture.importers.datasets import cli, totalcapture
from mvvbench.capture.importers.datasets.selection import Selection
from mvvbench.capture.validation import validate_capture
from mvvbench.skeleton.joints import JOINT_INDEX
from mvvbench.skeleton.kinematics import forward_kinematics

INCH = 0.0254
# The dataset's world (Y up, rest pose facing -Z) -> ours (Z up, facing +Y): x stays, y -> z, z -> -y.
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def configured(root: Path, output: Path, *overrides: str):
    return compose_config("import_dataset", ["name=totalcapture", f"root={root}", f"output={output}", "progress=false", *overrides])


def imported(root: Path, output: Path, *overrides: str) -> list[Path]:
    return cli.run(configured(root, output, *overrides))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("totalcapture")
    fixture = write_totalcapture(root, [(1, "walking2"), (4, "acting3")], frames=5)
    paths = imported(root, tmp_path_factory.mktemp("out"), "subjects=[1,4]")
    return fixture, paths


def one_take(tmp_path: Path, **fixture_options) -> Path:
    root = tmp_path / "tc"
    write_totalcapture(root, [(1, "walking2")], **fixture_options)
    return root


def test_each_subject_and_sequence_becomes_one_valid_capture(dataset):
    fixture, paths = dataset
    names = sorted(p.name for p in paths)
    assert names == ["s1_walking2.mcap", "s4_acting3.mcap"]
    for path in paths:
        capture = open_capture(path)
        assert validate_capture(capture).ok, validate_capture(capture)
        assert capture.metadata.dataset == "totalcapture"
        assert capture.metadata.camera_count == 8
        assert capture.metadata.frame_rate == TC_FPS
        assert capture.frame_count == 5
        assert capture.metadata.extra["matte_source"] == "background"


def test_a_known_point_lands_where_the_calibration_says_in_every_view(dataset):
    fixture, paths = dataset
    motion = fixture.motions[(1, "walking2")]
    capture = open_capture(next(p for p in paths if p.stem == "s1_walking2"))
    point_tc = motion.positions[0, 0] * INCH  # the hips at frame 0, the dataset's world, metres
    point_world = C @ point_tc
    for camera, dataset_camera in zip(capture.cameras, fixture.cameras, strict=True):
        expected = pixel_by_totalcapture_tooling(dataset_camera, point_tc, fixture.k1)
        np.testing.assert_allclose(camera.project(point_world[None])[0], expected, atol=1e-6)


def pixel_by_totalcapture_tooling(camera, point, k1):
    """The public tooling's projection: x = R X + t; xy = x[:2] / x[2]; xy *= 1 + k1 r^2; uv = K xy."""
    x = camera.R @ point + camera.t
    xy = x[:2] / x[2]
    xy = xy * (1 + k1 * (xy @ xy))
    return (camera.K @ [xy[0], xy[1], 1.0])[:2]


def test_positions_are_inches_in_y_up_turned_to_metres_in_z_up(dataset):
    fixture, paths = dataset
    motion = fixture.motions[(1, "walking2")]
    capture = open_capture(next(p for p in paths if p.stem == "s1_walking2"))
    positions = capture.poses().positions
    for ours, theirs in (("hips", "Hips"), ("chest", "Spine3"), ("head", "Head"), ("left_hand", "LeftHand"), ("right_foot", "RightFoot")):
        expected = motion.positions[:, motion.names.index(theirs)] @ C.T * INCH
        np.testing.assert_allclose(positions[:, JOINT_INDEX[ours]], expected, atol=1e-4)
    head, hips, foot = (positions[:, JOINT_INDEX[j], 2] for j in ("head", "hips", "left_foot"))
    assert np.all(head > hips) and np.all(hips > foot)
    assert positions[0, 0, 2] == pytest.approx(37 * INCH, abs=1e-4)  # the fixture's hips: 37 inches up


def test_orientations_are_read_as_xyzw_and_turned_into_our_axes(dataset):
    """A chain joint whose bone lies along our T-pose keeps the dataset's global rotation exactly (twist
    included): the stored rotations are the file's quaternions, x y z w, in our axes (C Q C^T)."""
    fixture, paths = dataset
    motion = fixture.motions[(1, "walking2")]
    capture = open_capture(next(p for p in paths if p.stem == "s1_walking2"))
    local = capture.poses().local_rotations
    _, glob = forward_kinematics(capture.skeleton, local, np.zeros((len(local), 3)))
    basis = Rotation.from_matrix(C)
    J = len(motion.names)
    for ours, theirs in (("left_forearm", "LeftForeArm"), ("right_upper_arm", "RightArm"), ("left_leg", "LeftLeg")):
        stored = Rotation.from_quat(glob[:, JOINT_INDEX[ours]], scalar_first=True)
        theirs_world = basis * motion.rotations[np.arange(len(local)) * J + motion.names.index(theirs)] * basis.inv()
        assert np.degrees((stored.inv() * theirs_world).magnitude()).max() < 1e-4


def test_the_ground_truth_error_against_the_dataset_joints_is_recorded(dataset):
    _, paths = dataset
    extra = open_capture(paths[0]).metadata.extra
    mean, worst = (float(part.split()[1]) for part in extra["ground_truth_error_mm"].split(", "))
    assert 0 <= mean <= worst < 0.1


def test_without_subjects_or_sequences_the_standard_protocol_is_imported():
    section = compose_config("import_dataset", ["name=totalcapture", "root=.", "output=."]).totalcapture
    pairs = totalcapture._chosen(Path("."), section, Selection())
    train = [
        (s, q)
        for s in (1, 2, 3)
        for q in ("rom1", "rom2", "rom3", "walking1", "walking3", "freestyle1", "freestyle2", "acting1", "acting2")
    ]
    test = [(s, q) for s in (1, 2, 3, 4, 5) for q in ("walking2", "freestyle3", "acting3")]
    assert pairs == train + test


def test_a_subject_alone_imports_every_sequence_it_has(tmp_path):
    root = tmp_path / "tc"
    write_totalcapture(root, [(2, "rom1"), (2, "walking2")], frames=3)
    assert [p.name for p in imported(root, tmp_path / "out", "subjects=[S2]")] == ["s2_rom1.mcap", "s2_walking2.mcap"]


def test_ground_truth_and_videos_in_folders_of_another_case_are_found(tmp_path):
    root = one_take(tmp_path, frames=3)
    video_dir = root / "s1" / "walking2"
    truth_dir = root / "S1" / "Walking2"
    truth_dir.mkdir(parents=True)
    for name in ("gt_skel_gbl_pos.txt", "gt_skel_gbl_ori.txt"):
        (video_dir / name).rename(truth_dir / name)
    (path,) = imported(root, tmp_path / "out", "subjects=[1]", "sequences=[walking2]")
    assert open_capture(path).frame_count == 3


# --- refusals: each names the file --------------------------------------------------------------


def refusal(root: Path, tmp_path: Path, *overrides: str) -> str:
    with pytest.raises(CaptureError) as caught:
        imported(root, tmp_path / "out", "subjects=[1]", "sequences=[walking2]", *overrides)
    return str(caught.value)


def test_a_missing_camera_video_is_refused_naming_it(tmp_path):
    root = one_take(tmp_path, frames=3)
    (root / "s1" / "walking2" / "TC_S1_walking2_cam5.mp4").unlink()
    assert "TC_S1_walking2_cam5.mp4: the video of camera 5 is missing" in refusal(root, tmp_path)


def test_a_camera_missing_from_the_calibration_is_refused_naming_it(tmp_path):
    root = one_take(tmp_path, frames=3, cameras=8)
    text = (root / "calibration.cal").read_text().splitlines()
    (root / "calibration.cal").write_text("\n".join(["7 1", *text[1 : 1 + 7 * 7]]) + "\n")
    message = refusal(root, tmp_path)
    assert "calibration.cal: has 7 cameras but the take has videos of cameras [8] too" in message


def test_videos_and_ground_truth_of_different_lengths_are_refused_naming_the_file(tmp_path):
    root = one_take(tmp_path, frames=4, video_frames=6)
    message = refusal(root, tmp_path)
    assert "gt_skel_gbl_pos.txt: 4 frames of ground truth but 6 video frames" in message
    assert "length_mismatch=shortest" in message


def test_length_mismatch_shortest_imports_the_frames_both_have(tmp_path):
    root = one_take(tmp_path, frames=4, video_frames=6)
    (path,) = imported(root, tmp_path / "out", "subjects=[1]", "sequences=[walking2]", "length_mismatch=shortest")
    assert open_capture(path).frame_count == 4


def test_videos_of_different_lengths_are_refused_naming_them(tmp_path):
    from support.dataset_layouts import write_video

    root = one_take(tmp_path, frames=3)
    write_video(root / "s1" / "walking2" / "TC_S1_walking2_cam2.mp4", 5, TC_FPS)
    assert "the videos have different frame counts (TC_S1_walking2_cam1.mp4: 3, TC_S1_walking2_cam2.mp4: 5" in refusal(root, tmp_path)


def test_an_unknown_joint_name_is_refused_naming_the_file(tmp_path):
    root = one_take(tmp_path, frames=3)
    path = root / "s1" / "walking2" / "gt_skel_gbl_pos.txt"
    path.write_text(path.read_text().replace("LeftHand", "LeftPalm", 1))
    assert "gt_skel_gbl_pos.txt: header names joints that are not in the dataset skeleton of totalcapture.yaml: ['LeftPalm']" in refusal(
        root, tmp_path
    )


def test_a_frame_line_of_the_wrong_length_is_refused_naming_the_line(tmp_path):
    root = one_take(tmp_path, frames=3)
    path = root / "s1" / "walking2" / "gt_skel_gbl_ori.txt"
    lines = path.read_text().splitlines()
    lines[2] = lines[2].rsplit(" ", 1)[0]
    path.write_text("\n".join(lines) + "\n")
    assert "gt_skel_gbl_ori.txt: line 3: 83 numbers, expected 84 (4 per joint of the header)" in refusal(root, tmp_path)


def test_orientations_and_positions_of_different_lengths_are_refused(tmp_path):
    root = one_take(tmp_path, frames=3)
    path = root / "s1" / "walking2" / "gt_skel_gbl_ori.txt"
    path.write_text("\n".join(path.read_text().splitlines()[:-1]) + "\n")
    assert "gt_skel_gbl_ori.txt: 2 frames of orientations but 3 of positions" in refusal(root, tmp_path)


def test_orientations_in_wxyz_order_are_refused(tmp_path):
    root = one_take(tmp_path, frames=4, quaternion_order="wxyz")
    message = refusal(root, tmp_path)
    assert "gt_skel_gbl_ori.txt: the orientations do not carry the bones of gt_skel_gbl_pos.txt" in message
    assert "quaternions must be x y z w" in message


def test_a_malformed_calibration_line_is_refused_naming_it(tmp_path):
    root = one_take(tmp_path, frames=3)
    lines = (root / "calibration.cal").read_text().splitlines()
    lines[2] = "1000 1000 32"
    (root / "calibration.cal").write_text("\n".join(lines) + "\n")
    assert "calibration.cal: line 3: camera 1: `fx fy cx cy`: expected 4 numbers, got 3" in refusal(root, tmp_path)


def test_an_oversized_ground_truth_file_is_refused_before_it_is_read(tmp_path):
    root = one_take(tmp_path, frames=40)
    limit_mib = 2 * (root / "calibration.cal").stat().st_size / 2**20  # the calibration passes, the 40 frames do not
    size = (root / "s1" / "walking2" / "gt_skel_gbl_pos.txt").stat().st_size
    assert f"gt_skel_gbl_pos.txt: {size} bytes is more than max_file_mib={limit_mib:g}" in refusal(
        root, tmp_path, f"max_file_mib={limit_mib}"
    )


def test_a_take_that_is_not_there_is_refused_naming_its_folder(tmp_path):
    root = one_take(tmp_path, frames=3)
    with pytest.raises(CaptureError, match=r"s3/walking2: no folder for subject 3, sequence walking2"):
        imported(root, tmp_path / "out", "subjects=[3]", "sequences=[walking2]")


def test_an_unknown_dataset_name_is_refused_listing_the_known_ones(tmp_path):
    with pytest.raises(ValueError, match=r"name = humaneva: must be one of .*totalcapture"):
        cli.run(compose_config("import_dataset", ["name=humaneva", f"root={tmp_path}", f"output={tmp_path}"]))


# --- the command ---------------------------------------------------------------------------------


def test_the_command_writes_the_takes(tmp_path, capsys):
    root = one_take(tmp_path, frames=3)
    mvvbench_cli.main(["import-dataset", "totalcapture", str(root), f"output={tmp_path / 'out'}", "subjects=[1]", "progress=false"])
    assert f"wrote {tmp_path / 'out' / 's1_walking2.mcap'}" in capsys.readouterr().out


def test_the_command_reports_a_refusal_in_one_line(tmp_path, capsys):
    root = one_take(tmp_path, frames=3)
    (root / "calibration.cal").unlink()
    with pytest.raises(SystemExit) as caught:
        mvvbench_cli.main(["import-dataset", "totalcapture", str(root), f"output={tmp_path / 'out'}", "subjects=[1]"])
    assert caught.value.code == 1
    err = capsys.readouterr().err.strip()
    assert err == f"mvvbench import-dataset: {root / 'calibration.cal'}: the calibration is missing"


# --- the standard protocol as configuration ------------------------------------------------------


def test_the_protocol_experiment_tests_on_the_standard_takes_and_trains_on_the_rest():
    from mvvbench.experiments.table2 import _held_out_sequences

    cfg = compose_config("run", ["experiment=table2_totalcapture"])
    section = compose_config("import_dataset", ["name=totalcapture", "root=.", "output=."]).totalcapture
    names = [f"s{s}_{q}" for s, q in totalcapture._chosen(Path("."), section, Selection())]
    fold, test = _held_out_sequences(cfg, names)
    expected = sorted(f"s{s}_{q}" for s in section.protocol.test.subjects for q in section.protocol.test.sequences)
    assert (fold, test) == ("paper", expected)
    assert len(test) == 15 and len(set(names) - set(test)) == 27  # the import's default writes exactly these 42 takes
    assert cfg.experiment.estimation_captures == "totalcapture" and cfg.representation.matte.source == "background"


def test_the_protocol_experiment_cross_validates_over_the_takes_as_table2_does():
    from mvvbench.experiments.table2 import _held_out_sequences
    from mvvbench.models.data import held_out_names

    cfg = compose_config("run", ["experiment=table2_totalcapture", "experiment.fold=1"])
    names = [f"s{s}_{q}" for s in (1, 2, 3) for q in ("acting1", "walking2", "rom1")]
    assert _held_out_sequences(cfg, names) == ("1", held_out_names(names, "1", int(cfg.experiment.ballet_folds), 1))


def test_the_protocol_experiment_refuses_test_takes_that_were_not_imported():
    from mvvbench.experiments.table2 import _held_out_sequences

    cfg = compose_config("run", ["experiment=table2_totalcapture"])
    with pytest.raises(ValueError, match=r"estimation_test_sequences: \['s1_acting3', .*\] are not among the captures"):
        _held_out_sequences(cfg, ["s1_walking2", "s1_rom1"])


def test_the_human36m_protocol_tests_on_subjects_9_and_11_and_trains_on_the_rest():
    from mvvbench.experiments.table2 import _held_out_sequences

    cfg = compose_config("run", ["experiment=table2_human36m"])
    section = compose_config("import_dataset", ["name=human36m", "root=.", "output=."]).human36m
    names = [f"s{s}_{action}" for s in section.subjects for action in ("directions_1", "walking", "sitting_down_2")]
    fold, test = _held_out_sequences(cfg, names)
    assert fold == "paper" and test == sorted(
        f"s{s}_{a}" for s in section.protocol.test.subjects for a in ("directions_1", "walking", "sitting_down_2")
    )
    assert cfg.representation.matte.source == "blue_dominance", "the shipped masks, keyed as blue"
    with pytest.raises(ValueError, match=r"estimation_test_subjects: no capture of \['s9', 's11'\]"):
        _held_out_sequences(cfg, ["s1_walking", "s5_walking"])
    with pytest.raises(ValueError, match="none is left to train on"):
        _held_out_sequences(cfg, ["s9_walking", "s11_walking"])


def test_an_option_outside_its_choices_is_refused_naming_it(tmp_path):
    root = one_take(tmp_path, frames=2)
    with pytest.raises(ValueError, match=r"length_mismatch must be one of \('refuse', 'shortest'\), got 'sometimes'"):
        imported(root, tmp_path / "out", "subjects=[1]", "length_mismatch=sometimes")
    with pytest.raises(ValueError, match=r"frame_stride >= 1"):
        imported(root, tmp_path / "out", "subjects=[1]", "frame_stride=0")


def test_frame_stride_and_max_frames_choose_the_frames_at_their_video_times(tmp_path):
    root = one_take(tmp_path, frames=7)
    (path,) = imported(root, tmp_path / "out", "subjects=[1]", "start_frame=1", "frame_stride=2", "max_frames=3")
    capture = open_capture(path)
    np.testing.assert_allclose(capture.timestamps_ns / 1e9, np.array([1, 3, 5]) / TC_FPS, atol=1e-6)
    assert capture.metadata.extra["source_frames"] == "1..5 step 2"
