"""BVH in and out: CMU recordings retargeted onto the 21 joints, our own files round-trip."""

from pathlib import Path

import numpy as np
import pytest

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.bvh import (
    BvhError,
    MotionClip,
    axis_to_world,
    file_forward_kinematics,
    load_bvh,
    load_joint_map,
    parse_bvh,
    retarget_position_error,
    save_bvh,
)
from mvvbench.skeleton.joints import JOINT_INDEX, JOINT_NAMES, MIRROR_INDEX, NUM_JOINTS, PARENTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics, mirror_local_rotations

BVH_DIR = Path("/usr/share/assimp/models/BVH")
CMU = BVH_DIR / "01_01.bvh"
BOXING = BVH_DIR / "Boxing_Toes.bvh"
needs_cmu = pytest.mark.skipif(not CMU.is_file(), reason="Debian package assimp-testmodels is not installed")


@pytest.fixture(scope="module")
def cmu_clip() -> MotionClip:
    return load_bvh(CMU, joint_map="cmu")


def file_positions_of_mapped_joints(path: Path, map_name: str) -> np.ndarray:
    bvh = parse_bvh(path)
    jmap = load_joint_map(map_name)
    C = axis_to_world(jmap.up_axis, jmap.forward_axis)
    mapped = [bvh.names.index(jmap.joints[name]) for name in JOINT_NAMES]
    return file_forward_kinematics(bvh)[0][:, mapped] @ C.T * jmap.scale


@needs_cmu
def test_cmu_recording_reads_at_its_frame_rate_in_metres(cmu_clip):
    assert cmu_clip.frame_count == 2752 and cmu_clip.frame_rate == 120.0
    positions = cmu_clip.positions()
    height = positions[0, JOINT_INDEX["head"], 2] - positions[0, JOINT_INDEX["left_toe"], 2]
    assert 1.3 < height < 1.9, "CMU units converted to metres, Z up"


@needs_cmu
def test_cmu_chain_bones_follow_the_recordings_bone_directions(cmu_clip):
    ours = cmu_clip.positions()
    theirs = file_positions_of_mapped_joints(CMU, "cmu")
    for k in range(1, NUM_JOINTS):
        j = PARENTS[k]
        if sum(p == j for p in PARENTS) > 1 or cmu_clip.skeleton.bone_lengths[k] < 1e-6:
            continue  # branch bones are least-squares fits; zero bones have no direction
        a, b = ours[:, k] - ours[:, j], theirs[:, k] - theirs[:, j]
        cos = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
        assert np.degrees(np.arccos(np.clip(cos.min(), -1, 1))) < 0.01, JOINT_NAMES[k]


@needs_cmu
def test_cmu_joint_positions_follow_the_mapped_joints_closely():
    error = retarget_position_error(CMU, joint_map="cmu")
    assert error[:, 0].max() < 1e-9, "the root is the recording's hips"
    assert error.mean() < 0.025 and error.max() < 0.06, f"mean {error.mean():.3f} m, max {error.max():.3f} m"


@needs_cmu
def test_recording_without_extra_joints_retargets_exactly():
    with pytest.warns(UserWarning, match="header declares 3069 frames"):
        error = retarget_position_error(BOXING, joint_map="biovision")
    assert error.max() < 1e-6


@needs_cmu
def test_joint_map_is_found_from_the_files_joint_names():
    clip = load_bvh(CMU)
    np.testing.assert_allclose(clip.skeleton.offsets, load_bvh(CMU, joint_map="cmu").skeleton.offsets)


@needs_cmu
def test_retargeted_rest_pose_is_our_t_pose(cmu_clip):
    rest = forward_kinematics(cmu_clip.skeleton, np.tile(quat.IDENTITY, (1, NUM_JOINTS, 1)), np.zeros((1, 3)))[0][0]
    assert rest[JOINT_INDEX["left_hand"], 0] < rest[JOINT_INDEX["left_upper_arm"], 0] < 0, "left arm towards -X"
    assert rest[JOINT_INDEX["left_toe"], 1] > rest[JOINT_INDEX["left_foot"], 1], "facing +Y"
    assert rest[JOINT_INDEX["head"], 2] > rest[JOINT_INDEX["chest"], 2] > rest[JOINT_INDEX["left_foot"], 2]


@needs_cmu
def test_scale_overrides_the_maps_unit():
    a = load_bvh(CMU, joint_map="cmu", scale=0.01)
    b = load_bvh(CMU, joint_map="cmu", scale=0.02)
    np.testing.assert_allclose(b.root_positions, 2 * a.root_positions)
    np.testing.assert_allclose(b.skeleton.offsets, 2 * a.skeleton.offsets)


@needs_cmu
def test_saved_clip_reads_back_identically(cmu_clip, tmp_path):
    clip = MotionClip(cmu_clip.skeleton, cmu_clip.local_rotations[::40], cmu_clip.root_positions[::40], 3.0)
    back = load_bvh(save_bvh(tmp_path / "clip.bvh", clip))
    np.testing.assert_allclose(back.skeleton.offsets, clip.skeleton.offsets, atol=1e-7)
    np.testing.assert_allclose(back.root_positions, clip.root_positions, atol=1e-7)
    assert np.all(quat.angle_between(back.local_rotations, clip.local_rotations) < 1e-6)
    assert back.frame_rate == pytest.approx(3.0)


def test_written_file_is_y_up_with_the_left_arm_towards_plus_x(tmp_path):
    skeleton = Skeleton.standard(1.8)
    clip = MotionClip(skeleton, np.tile(quat.IDENTITY, (2, NUM_JOINTS, 1)), np.array([[0.0, 0.0, 0.95]] * 2), 25.0)
    bvh = parse_bvh(save_bvh(tmp_path / "t.bvh", clip))
    assert bvh.names == list(JOINT_NAMES)
    offsets = {j.name: j.offset for j in bvh.joints}
    assert offsets["left_upper_arm"][0] > 0 and offsets["spine"][1] > 0, "BVH convention: Y up, left +X, cm"
    np.testing.assert_allclose(offsets["hips"], [0, 95.4, 0], atol=1e-4)
    assert bvh.joints[0].channels[:3] == ["Xposition", "Yposition", "Zposition"]
    np.testing.assert_allclose(bvh.motion[:, 1], 95.0)


def test_mirrored_pose_negates_x_of_the_swapped_joints():
    skeleton = Skeleton.standard(1.7)
    q = quat.from_axis_angle(np.random.default_rng(0).normal(0, 0.5, (1, NUM_JOINTS, 3)))
    root = np.array([[0.0, 0.0, 0.9]])
    pos = forward_kinematics(skeleton, q, root)[0][0]
    mirrored = forward_kinematics(skeleton, mirror_local_rotations(q), root)[0][0]
    np.testing.assert_allclose(mirrored[list(MIRROR_INDEX)], pos * np.array([-1.0, 1.0, 1.0]), atol=1e-12)


def test_truncated_motion_names_the_file_and_the_counts(tmp_path):
    skeleton = Skeleton.standard(1.7)
    clip = MotionClip(skeleton, np.tile(quat.IDENTITY, (3, NUM_JOINTS, 1)), np.zeros((3, 3)), 25.0)
    text = save_bvh(tmp_path / "t.bvh", clip).read_text()
    bad = tmp_path / "cut.bvh"
    bad.write_text(text[: len(text) - 200])
    with pytest.raises(BvhError, match=r"cut\.bvh: expected 3 frames x 66 channels"):
        load_bvh(bad)


def test_unknown_channel_names_the_line(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 1 Wrotation\n}\nMOTION\nFrames: 0\nFrame Time: 0.04\n")
    with pytest.raises(BvhError, match=r"bad\.bvh, line 5: unknown channels \['Wrotation'\]"):
        parse_bvh(bad)


@needs_cmu
def test_map_naming_missing_joints_lists_them(tmp_path):
    jmap = dict(load_joint_map("cmu").joints)
    jmap["head"] = "NoSuchHead"
    with pytest.raises(BvhError, match="NoSuchHead"):
        load_bvh(CMU, joint_map={"joints": jmap, "unit": "cm"})


def test_resampling_keeps_the_ends_and_changes_the_rate():
    skeleton = Skeleton.standard(1.7)
    q = quat.from_axis_angle(np.linspace([0, 0, 0], [0, 0, 1.0], 121)[:, None, :].repeat(NUM_JOINTS, 1))
    clip = MotionClip(skeleton, q, np.linspace([0, 0, 1], [1, 0, 1], 121), 120.0)
    out = clip.resampled(25.0)
    assert out.frame_count == 26 and out.frame_rate == 25.0
    np.testing.assert_allclose(quat.to_axis_angle(out.local_rotations[-1, 0]), [0, 0, 1.0], atol=1e-9)
    np.testing.assert_allclose(out.root_positions[13], [0.52, 0, 1], atol=1e-9)


