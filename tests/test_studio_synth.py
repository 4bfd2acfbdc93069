"""`mvvbench synth` at the smoke size: files, labels, metadata, and the Done-when silhouette check."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from support.quaternion import angle_between, to_euler

from mvvbench.capture import open_capture
from mvvbench.capture.validation import validate_capture
from mvvbench.skeleton.bvh_writer import save_bvh
from mvvbench.skeleton.joints import NUM_JOINTS
from mvvbench.skeleton.motion import MotionClip
from mvvbench.studio import synthesise
from mvvbench.studio.poses import ballet_motion
from mvvbench.studio.studio import Studio, rng_for
from mvvbench.studio.synthesise import plan

CMU = Path("/usr/share/assimp/models/BVH/01_01.bvh")


@pytest.fixture(scope="module")
def synth_config(compose_config):
    """``synth_config(*overrides)``: the smoke ``synth`` config with ``overrides``."""
    return lambda *overrides: compose_config("synth", ["profile=smoke", "output=unused", *overrides])


@pytest.fixture(scope="module")
def rom(tmp_path_factory, synth_config):
    cfg = synth_config("dataset=rom")
    (path,) = synthesise(cfg, tmp_path_factory.mktemp("rom") / "rom.mcap")
    return cfg, path


@pytest.fixture(scope="module")
def ballet(tmp_path_factory, synth_config):
    cfg = synth_config("dataset=ballet")
    return cfg, synthesise(cfg, tmp_path_factory.mktemp("ballet"))


def test_rom_labels_every_frame_with_class_performer_and_sequence(rom):
    cfg, path = rom
    with open_capture(path) as capture:
        labels = capture.labels()
        assert capture.frame_count == 3 * 20 * 1 == len(labels)
        assert {lab.pose_class for lab in labels} == set(range(20))
        assert {lab.performer for lab in labels} == {"p00", "p01", "p02"}
        assert all(lab.pose_name and lab.sequence for lab in labels)
        names = {lab.pose_name for lab in labels}
        assert {n.replace("left_", "right_") for n in names if n.startswith("left_")} <= names
        assert capture.metadata.camera_count == 8 and capture.skeleton is None
        assert validate_capture(capture).ok


def test_rom_performers_differ_in_proportions(rom):
    _, path = rom
    with open_capture(path) as capture:
        poses, labels = capture.poses(), capture.labels()
    heights = {lab.performer: offsets[0, 2] for lab, offsets in zip(labels, poses.bone_offsets)}
    assert len(set(np.round(list(heights.values()), 4))) == 3


def test_ground_truth_joints_project_inside_the_silhouette_in_every_view(rom):
    cfg, path = rom
    studio = Studio.from_config(cfg)
    with open_capture(path) as capture:
        poses, labels = capture.poses(), capture.labels()
        performer_index = {p.name: i for i, p in enumerate(studio.performers)}
        for i in range(0, capture.frame_count, 7):
            frame = capture.frame(i)
            # the exact silhouettes: re-render the frame from its stored pose
            rendered, masks = studio.render(
                performer_index[labels[i].performer], poses.local_rotations[i], poses.root_positions[i], rng_for(cfg.seed, "noise", 0, i)
            )
            for camera, image, ours, mask in zip(capture.cameras, frame.images, rendered, masks, strict=True):
                assert np.abs(image.astype(int) - ours).mean() < 3, "stored image is the rendered one, JPEG aside"
                uv = np.round(camera.project(poses.positions[i])).astype(int)
                assert np.all((uv >= 0) & (uv < [camera.width, camera.height])), f"frame {i}: a joint outside {camera.name}"
                assert mask[uv[:, 1], uv[:, 0]].all(), f"frame {i}, {camera.name}: joints outside the silhouette"


def test_silhouette_shows_in_the_stored_images(rom):
    cfg, path = rom
    studio = Studio.from_config(cfg)
    with open_capture(path) as capture:
        frame = capture.frame(0)
        for image, backdrop, camera in zip(frame.images, studio.backdrops, capture.cameras, strict=True):
            changed = np.abs(image.astype(np.float32) - backdrop.image).max(-1) > 30
            changed = cv2.dilate(changed.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
            uv = np.round(camera.project(frame.pose.positions)).astype(int)
            assert changed[uv[:, 1], uv[:, 0]].mean() > 0.8


def test_same_seed_same_bytes_other_seed_other_bytes(rom, tmp_path, synth_config):
    cfg, path = rom
    again = synthesise(cfg, tmp_path / "again.mcap")[0]
    other = synthesise(synth_config("dataset=rom", f"seed={cfg.seed + 1}"), tmp_path / "other.mcap")[0]
    with open_capture(path) as a, open_capture(again) as b, open_capture(other) as c:
        assert a.digest == b.digest != c.digest
        assert a.encoded_images(5) == b.encoded_images(5)


def test_ballet_writes_five_sequences_in_the_papers_volume(ballet):
    cfg, paths = ballet
    assert [p.stem for p in paths] == ["plie", "arabesque", "releve", "port_de_bras", "turns"]
    for path in paths:
        with open_capture(path) as capture:
            meta = capture.metadata
            assert meta.frame_rate == 25.0 and meta.camera_count == 9 and meta.sequence == path.stem
            np.testing.assert_allclose(meta.volume_max - meta.volume_min, [8.0, 4.0, 2.0])
            assert capture.frame_count == 12 and capture.skeleton is not None
            positions = capture.poses().positions
            assert positions.shape == (12, NUM_JOINTS, 3)
            step = np.linalg.norm(np.diff(positions, axis=0), axis=-1).max()
            assert step < 0.25, f"{path.stem}: continuous motion at 25 fps, got a {step:.2f} m jump"
            assert np.all(positions[..., 2] > 0.0)


def test_ballet_turns_rotate_the_dancer(ballet, synth_config):
    cfg, paths = ballet
    turns = next(p for p in paths if p.stem == "turns")
    cfg2 = synth_config("dataset=ballet", "studio.ballet.frames_per_sequence=60")
    seq = next(s for s in cfg2.dataset.sequences if s.name == "turns")
    skeleton = Studio.from_config(cfg2).performers[0].skeleton
    q, _ = ballet_motion(seq, cfg2.dataset.moves, cfg2.dataset.base_pose, skeleton, 60, 25.0, np.zeros(3))
    yaw = np.unwrap(to_euler(q[:, 0], "zyx")[:, 0])
    assert yaw.max() - yaw.min() > 2 * np.pi, "a pirouette turns more than once"
    assert turns.is_file()


def test_ballet_plan_is_deterministic_for_a_seed(synth_config):
    cfg = synth_config("dataset=ballet")
    a, b = (plan(cfg, Studio.from_config(cfg), Path("unused")) for _ in range(2))
    for x, y in zip(a, b, strict=True):
        assert x.name == y.name
        np.testing.assert_array_equal(x.local_rotations, y.local_rotations)
        np.testing.assert_array_equal(x.root_positions, y.root_positions)


def test_ballet_from_a_bvh_recording_of_the_dancer(tmp_path, synth_config):
    """``motion.source: bvh`` drives the dancer from a recording (here one of our own motions, saved as BVH)."""
    cfg = synth_config("dataset=ballet", "studio.ballet.frames_per_sequence=30")
    seq = next(s for s in cfg.dataset.sequences if s.name == "releve")
    skeleton = Studio.from_config(cfg).performers[0].skeleton
    q, roots = ballet_motion(seq, cfg.dataset.moves, cfg.dataset.base_pose, skeleton, 30, 25.0, np.zeros(3))
    recording = save_bvh(tmp_path / "recorded.bvh", MotionClip(skeleton, q, roots, 25.0))
    bvh = synth_config(
        "dataset=ballet", "dataset.motion.source=bvh", f"dataset.motion.bvh_files=[{recording}]", "studio.ballet.frames_per_sequence=4"
    )
    (path,) = synthesise(bvh, tmp_path / "out")
    with open_capture(path) as capture:
        assert path.stem == "recorded" and capture.frame_count == 4
        assert capture.metadata.extra["motion_source"] == "bvh"
        assert np.all(angle_between(capture.poses().local_rotations, q[:4]) < 1e-4)


@pytest.mark.skipif(not CMU.is_file(), reason="Debian package assimp-testmodels is not installed")
def test_ballet_from_a_bvh_recording(tmp_path, synth_config):
    cfg = synth_config(
        "dataset=ballet", "dataset.motion.source=bvh", f"dataset.motion.bvh_files=[{CMU}]", "studio.ballet.frames_per_sequence=4"
    )
    (path,) = synthesise(cfg, tmp_path)
    with open_capture(path) as capture:
        assert path.stem == "01_01" and capture.frame_count == 4
        assert capture.metadata.extra["motion_source"] == "bvh"


def test_ballet_refuses_a_single_file_output(tmp_path, synth_config):
    with pytest.raises(ValueError, match="give a directory"):
        synthesise(synth_config("dataset=ballet"), tmp_path / "ballet.mcap")
