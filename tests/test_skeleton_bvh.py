"""BVH in and out: CMU recordings retargeted onto the 21 joints, our own files round-trip."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from support.quaternion import angle_between, to_axis_angle

from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.bvh_file import BvhError, axis_to_world, file_forward_kinematics, parse_bvh
from mvvbench.skeleton.bvh_joint_maps import joint_map_dir, load_joint_map
from mvvbench.skeleton.bvh_reader import load_bvh, retarget_position_error
from mvvbench.skeleton.bvh_writer import save_bvh
from mvvbench.skeleton.joints import JOINT_INDEX, JOINT_NAMES, MIRROR_INDEX, NUM_JOINTS, PARENTS, Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics, mirror_local_rotations
from mvvbench.skeleton.motion import MotionClip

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
    mapped = [bvh.names.index(target.joint) for target in jmap.resolve(bvh)]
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
    assert np.all(angle_between(back.local_rotations, clip.local_rotations) < 1e-6)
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
    jmap = yaml.safe_load((joint_map_dir() / "cmu.yaml").read_text())
    jmap["joints"]["head"] = "NoSuchHead"
    with pytest.raises(BvhError, match=r"names joints the file lacks: \['head: NoSuchHead'\]"):
        load_bvh(CMU, joint_map=jmap)


def test_resampling_keeps_the_ends_and_changes_the_rate():
    skeleton = Skeleton.standard(1.7)
    q = quat.from_axis_angle(np.linspace([0, 0, 0], [0, 0, 1.0], 121)[:, None, :].repeat(NUM_JOINTS, 1))
    clip = MotionClip(skeleton, q, np.linspace([0, 0, 1], [1, 0, 1], 121), 120.0)
    out = clip.resampled(25.0)
    assert out.frame_count == 26 and out.frame_rate == 25.0
    np.testing.assert_allclose(to_axis_angle(out.local_rotations[-1, 0]), [0, 0, 1.0], atol=1e-9)
    np.testing.assert_allclose(out.root_positions[13], [0.52, 0, 1], atol=1e-9)


# --- joint maps: End Sites, candidates and optional joints, on files written here ---------------

BIOVISION = yaml.safe_load((joint_map_dir() / "biovision.yaml").read_text())["joints"]
FILE_AXES = axis_to_world("y", "z")  # BVH: Y up, facing +Z


def biovision_name(ours: str) -> str:
    """The classic Biovision name of our joint (Ab for the spine, Chest for the chest, LeftToes)."""
    entry = BIOVISION[ours]
    return "Chest" if ours == "chest" else entry[0] if isinstance(entry, list) else entry


def write_bvh(
    path: Path, joints: list[tuple[str, str | None, np.ndarray, np.ndarray | None]], angles: dict[str, np.ndarray], root: np.ndarray
) -> Path:
    """A BVH file: ``joints`` (name, parent name or None, offset cm, End Site offset cm or None),
    parents first; ``angles`` (F, 3) ZXY degrees per joint name (zero when absent); ``root`` (F, 3) cm."""
    lines = ["HIERARCHY"]
    order: list[str] = []

    def write(i: int, depth: int) -> None:
        name, parent, offset, tip = joints[i]
        order.append(name)
        pad = "  " * depth
        lines.extend([f"{pad}{'JOINT' if parent else 'ROOT'} {name}", f"{pad}{{", f"{pad}  OFFSET {' '.join(map(str, offset))}"])
        channels = "Zrotation Xrotation Yrotation"
        lines.append(f"{pad}  CHANNELS 3 {channels}" if parent else f"{pad}  CHANNELS 6 Xposition Yposition Zposition {channels}")
        for k, joint in enumerate(joints):
            if joint[1] == name:
                write(k, depth + 1)
        if tip is not None:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(map(str, tip))}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    write(0, 0)
    F = len(root)
    columns = [root] + [angles.get(name, np.zeros((F, 3))) for name in order]
    lines += ["MOTION", f"Frames: {F}", "Frame Time: 0.04"] + [" ".join(f"{x:.9f}" for x in row) for row in np.concatenate(columns, 1)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def body() -> dict:
    """Our standard body in BVH axes and centimetres, with random ZXY angles (spine and toes kept
    straight, so variants that lack those joints describe the same motion)."""
    offsets = Skeleton.standard(1.75).offsets @ FILE_AXES * 100.0  # rows: C^T @ offset
    rng = np.random.default_rng(3)
    F = 6
    angles = {name: rng.uniform(-35, 35, (F, 3)) for name in JOINT_NAMES if name not in ("spine", "left_toe", "right_toe")}
    angles["hips"] = angles["hips"] * 0.3
    root = np.column_stack([rng.uniform(-50, 50, F), np.full(F, 95.0), rng.uniform(-50, 50, F)])
    tips = {name: offsets[JOINT_INDEX[name]] * 0.5 for name in JOINT_NAMES if JOINT_INDEX[name] not in PARENTS}
    return {"offsets": offsets, "angles": angles, "root": root, "tips": tips}


def full_body_joints(body: dict, names: dict[str, str] | None = None) -> list[tuple[str, str | None, np.ndarray, np.ndarray | None]]:
    """Our 21 joints under biovision names (``names`` overrides some), with End Sites on the leaves."""
    name = {n: (names or {}).get(n, biovision_name(n)) for n in JOINT_NAMES}
    return [
        (name[n], name[JOINT_NAMES[PARENTS[j]]] if PARENTS[j] >= 0 else None, body["offsets"][j], body["tips"].get(n))
        for j, n in enumerate(JOINT_NAMES)
    ]


def renamed_angles(body: dict, names: dict[str, str] | None = None) -> dict[str, np.ndarray]:
    return {(names or {}).get(n, biovision_name(n)): a for n, a in body["angles"].items()}


@pytest.fixture(scope="module")
def full_file(body, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bvh") / "full.bvh"
    return write_bvh(path, full_body_joints(body), renamed_angles(body), body["root"])


@pytest.fixture(scope="module")
def full_positions(full_file) -> np.ndarray:
    return load_bvh(full_file, joint_map="biovision").positions()


def test_the_written_biovision_body_reads_exactly(full_file):
    assert retarget_position_error(full_file, joint_map="biovision").max() < 1e-9


def test_toes_given_as_the_ankles_end_sites_read_as_toe_joints(body, full_positions, tmp_path):
    toe_tips = {f"{side}Ankle": body["offsets"][JOINT_INDEX[f"{side.lower()}_toe"]] for side in ("Left", "Right")}
    joints = [(n, p, o, toe_tips.get(n, t)) for n, p, o, t in full_body_joints(body) if not n.endswith("Toes")]
    toeless = write_bvh(tmp_path / "toeless.bvh", joints, renamed_angles(body), body["root"])
    clip = load_bvh(toeless)  # the biovision map is chosen: its toes fall back to the End Sites
    np.testing.assert_allclose(clip.positions(), full_positions, atol=1e-9)
    assert retarget_position_error(toeless).max() < 1e-9


def test_two_chest_joints_map_the_upper_one_to_our_chest(body, full_positions, tmp_path):
    # Chest (our spine's place) and Chest2 (where neck and collars branch), no Ab.
    names = {"spine": "Chest", "chest": "Chest2"}
    path = write_bvh(tmp_path / "two_chests.bvh", full_body_joints(body, names), renamed_angles(body, names), body["root"])
    targets = load_joint_map("biovision").resolve(parse_bvh(path))
    assert (str(targets[JOINT_INDEX["spine"]]), str(targets[JOINT_INDEX["chest"]])) == ("Chest", "Chest2")
    np.testing.assert_allclose(load_bvh(path).positions(), full_positions, atol=1e-9)


def test_an_optional_spine_the_file_lacks_is_placed_between_hips_and_chest(body, full_positions, tmp_path):
    # No Ab: the one Chest joint sits where the spine + chest bones end. Standard spine and chest
    # bones are collinear, so the placed spine is where the full file's straight spine is.
    spine_and_chest = body["offsets"][JOINT_INDEX["spine"]] + body["offsets"][JOINT_INDEX["chest"]]
    joints = [(n, "Hips", spine_and_chest, t) if n == "Chest" else (n, p, o, t) for n, p, o, t in full_body_joints(body) if n != "Ab"]
    path = write_bvh(tmp_path / "no_ab.bvh", joints, renamed_angles(body), body["root"])
    assert load_joint_map("biovision").resolve(parse_bvh(path))[JOINT_INDEX["spine"]] is None
    np.testing.assert_allclose(load_bvh(path).positions(), full_positions, atol=1e-9)


def test_an_optional_toe_with_no_place_in_the_file_extends_the_foot(body, full_positions, tmp_path):
    # No toe joints, no End Sites on the ankles; frame 0 is the rest pose (all angles zero).
    joints = [(n, p, o, None if n.endswith("Ankle") else t) for n, p, o, t in full_body_joints(body) if not n.endswith("Toes")]
    angles = {k: np.vstack([np.zeros((1, 3)), a]) for k, a in renamed_angles(body).items()}
    path = write_bvh(tmp_path / "no_toes.bvh", joints, angles, np.vstack([body["root"][:1], body["root"]]))
    with pytest.raises(BvhError, match=r"lacks: \['left_toe: LeftToes \| LeftAnkle \(End Site\)'"):
        load_bvh(path, joint_map="biovision")
    jmap = {
        "joints": {n: v for n, v in BIOVISION.items() if not n.endswith("_toe")},
        "unit": "cm",
        "optional": ["spine", "left_toe", "right_toe"],
    }
    positions = load_bvh(path, joint_map=jmap).positions()
    toes = [JOINT_INDEX["left_toe"], JOINT_INDEX["right_toe"]]
    others = [j for j in range(NUM_JOINTS) if j not in toes]
    np.testing.assert_allclose(positions[1:, others], full_positions[:, others], atol=1e-9)
    # At rest the toe points forward (+Y) by the standard toe fraction of the file's rest height
    # (from the ankles, now the lowest points, to the head's End Site).
    head_top = positions[0, JOINT_INDEX["head"], 2] + 0.01 * body["tips"]["head"][1]
    for toe, foot in zip(toes, (JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]), strict=True):
        height_m = head_top - positions[0, foot, 2]
        np.testing.assert_allclose(positions[0, toe] - positions[0, foot], [0.0, 0.090 * height_m, 0.0], atol=1e-9)
        lengths = np.linalg.norm(positions[:, toe] - positions[:, foot], axis=-1)
        np.testing.assert_allclose(lengths, lengths[0], atol=1e-9)  # the toe moves rigidly with the foot


def test_joint_maps_that_cannot_work_are_refused_naming_the_entry():
    base = {"joints": {n: biovision_name(n) for n in JOINT_NAMES}, "unit": "cm"}
    with pytest.raises(BvhError, match=r"\['hips', 'chest'\] cannot be optional"):
        load_joint_map({**base, "optional": ["chest", "hips"]})
    with pytest.raises(BvhError, match=r"entry head: expected a file joint name, \{end_site: NAME\} or a list"):
        load_joint_map({**base, "joints": {**base["joints"], "head": {"tip_of": "Neck"}}})
    with pytest.raises(BvhError, match="hips must be a file joint, not an End Site"):
        load_joint_map({**base, "joints": {**base["joints"], "hips": {"end_site": "Hips"}}})
    with pytest.raises(BvhError, match=r"missing our joints \['left_toe'\]"):
        load_joint_map({**base, "joints": {n: v for n, v in base["joints"].items() if n != "left_toe"}})
