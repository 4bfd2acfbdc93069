"""Whole-capture features: the FeatureSet contract, the cache, the CLI, mattes and decoding."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from config_support import representation, representation_config
from support.analytic import camera_ring, mannequin, render_studio_image

from mvvbench.capture import format as fmt
from mvvbench.capture.writer import CaptureWriter
from mvvbench.skeleton.joints import Skeleton
from mvvbench.skeleton.kinematics import forward_kinematics
from mvvbench.volume import FrontEnd, blue_dominance, difference_matte, fit_background
from mvvbench.volume.features import FeatureSet, extract_features

VOLUME_MIN, VOLUME_MAX = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 2.0])
FRAMES = 6
SMALL = ["histogram.bins=16", "decode.reduction=2"]


def small(name: str = "spatial") -> dict:
    """The ``name`` representation of conf/representation/ with 16 bins, decoded at 1/2."""
    return representation(name, SMALL)


def studio_frames(count: int) -> tuple[list, list[list[np.ndarray]]]:
    """A 5-camera blue-screen studio and ``count`` frames of a mannequin walking +X and turning."""
    cameras = camera_ring(5, radius=4.0, target=(0.0, 0.0, 1.0), focal_px=200.0, width=160, height=120)
    return cameras, [[render_studio_image(c, mannequin((0.1 * i - 0.2, 0.0, 0.0), heading=0.5 * i)) for c in cameras] for i in range(count)]


@pytest.fixture(scope="module")
def capture_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("capture") / "studio.mcap"
    cameras, frames = studio_frames(FRAMES)
    skeleton = Skeleton.standard()
    metadata = fmt.CaptureMetadata(
        dataset="test",
        generator="tests",
        generator_version="1",
        seed=0,
        volume_min=VOLUME_MIN,
        volume_max=VOLUME_MAX,
        frame_rate=25.0,
        camera_count=len(cameras),
        sequence="walk",
    )
    rotations = np.tile([1.0, 0.0, 0.0, 0.0], (FRAMES, 21, 1))
    roots = np.stack([[0.1 * i - 0.2, 0.0, 0.95] for i in range(FRAMES)])
    positions, _ = forward_kinematics(skeleton, rotations, roots)
    with CaptureWriter(path, metadata=metadata, cameras=cameras, skeleton=skeleton) as writer:
        for i, images in enumerate(frames):
            pose = fmt.FramePose(rotations[i], positions[i], roots[i], skeleton.offsets)
            label = fmt.FrameLabel(pose_class=i % 3, pose_name=f"pose{i % 3}", performer="p1", sequence="walk")
            writer.write_frame(i * 40_000_000, images, pose=pose, label=label)
    return path


def test_extract_features_writes_the_feature_set_and_serves_a_second_call_from_the_cache(capture_path, tmp_path) -> None:
    from mvvbench.base.content_store import StageCache

    stored = extract_features(capture_path, small(), cache_dir=tmp_path, progress=False)
    features = FeatureSet.load(stored)
    assert features.histograms.shape == (FRAMES, 5, 16, 16) and features.histograms.dtype == np.float32
    assert isinstance(features.histograms, np.memmap)
    assert features.centroids.shape == (FRAMES, 3) and np.all(np.isfinite(features.centroids))
    # The hull's centroid follows the performer's hips (which walk +X), within the body's lean.
    assert np.abs(features.centroids[:, :2] - features.joint_positions[:, 0, :2]).max() < 0.15
    assert features.joint_positions.shape == (FRAMES, 21, 3) and features.local_rotations.shape == (FRAMES, 21, 4)
    np.testing.assert_array_equal(features.pose_class, np.arange(FRAMES) % 3)
    assert list(features.performer) == ["p1"] * FRAMES and list(features.frame_index) == list(range(FRAMES))
    assert features.histograms.max() > 0 and np.all(features.thresholds > 0)
    assert features.meta["decode_reduction"] == 2
    again = extract_features(capture_path, small(), cache_dir=tmp_path, progress=False)
    assert again == stored
    assert [e["event"] for e in StageCache(tmp_path).events()] == ["computed", "hit"]
    other = extract_features(capture_path, small("dft"), cache_dir=tmp_path, progress=False)
    assert other != stored and FeatureSet.load(other).histograms.shape == (FRAMES, 5, 16, 9)


def test_worker_processes_give_the_same_features(capture_path, tmp_path) -> None:
    alone = FeatureSet.load(extract_features(capture_path, small(), cache_dir=tmp_path / "a", workers=1, progress=False))
    pooled = FeatureSet.load(extract_features(capture_path, small(), cache_dir=tmp_path / "b", workers=2, chunk_frames=2, progress=False))
    np.testing.assert_array_equal(alone.histograms, pooled.histograms)


def test_cli_writes_npz_and_npy_directory(capture_path, tmp_path, monkeypatch) -> None:
    from mvvbench.cli import main

    monkeypatch.chdir(tmp_path)
    main(["features", str(capture_path), "output=out.npz", "profile=smoke", "representation.histogram.bins=16", "cache_dir=cache"])
    with np.load(tmp_path / "out.npz") as npz:
        assert npz["histograms"].shape == (FRAMES, 5, 16, 16)
        assert json.loads(str(npz["meta"]))["capture_digest"]
    main(["features", str(capture_path), "output=out_dir", "representation=dft", "profile=smoke", "cache_dir=cache"])
    assert FeatureSet.load(tmp_path / "out_dir").histograms.shape == (FRAMES, 5, 32, 17)


def test_blue_dominance_is_eq1_and_black_is_background() -> None:
    image = np.array([[[255, 0, 0], [0, 0, 255], [100, 50, 50], [0, 0, 0]]], np.uint8)  # BGR
    np.testing.assert_allclose(blue_dominance(image)[0], [0.0, 1.0, 0.5, 0.0], atol=1e-6)


def test_background_subtraction_matte_separates_a_moving_performer() -> None:
    camera = camera_ring(6, radius=4.0, target=(0.0, 0.0, 1.0), focal_px=240.0, width=192, height=144)[0]  # on +X
    rng = np.random.default_rng(7)
    backdrop = rng.integers(60, 200, (camera.height, camera.width, 3), dtype=np.uint8)  # a cluttered room, no blue screen
    frames = []
    for y in np.linspace(-1.2, 1.2, 9):  # the performer crosses the view, so each pixel is mostly background
        image = render_studio_image(camera, mannequin((0.0, y, 0.0)), performer_bgr=(30, 30, 30), screen_bgr=(0, 0, 0))
        frames.append(np.where(image.any(axis=2, keepdims=True), image, backdrop))
    performer = np.any(frames[4] != backdrop, axis=2)
    # MOG2's background is a running mean that 9 frames do not fully converge: a looser bound.
    for model, background_level in (("median", 0.05), ("mog2", 0.25)):
        matte = difference_matte(frames[4], fit_background(frames, model=model), scale=25.0)
        assert matte[performer].mean() > 0.9 and matte[~performer].mean() < background_level


def test_failed_extraction_leaves_no_cache_entry(capture_path, tmp_path, monkeypatch) -> None:
    from mvvbench.base.content_store import StageCache
    from mvvbench.volume import features

    def broken(frames: tuple[int, int]):
        raise RuntimeError("disk full")

    monkeypatch.setattr(features, "_process_chunk", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        extract_features(capture_path, small(), cache_dir=tmp_path, workers=1, progress=False)
    assert not list((tmp_path / "objects").rglob("*.npy")) and not list((tmp_path / "tmp").iterdir())
    monkeypatch.undo()
    extract_features(capture_path, small(), cache_dir=tmp_path, workers=1, progress=False)
    assert [e["event"] for e in StageCache(tmp_path).events()] == ["failed", "computed"]


def test_reduced_decode_gives_the_same_hull_as_full_decode() -> None:
    """At 320 x 240 a 5 cm voxel spans 5 pixels at the volume centre, 2.5 decoded at 1/2 (the
    reduction ``auto`` picks here) and 1.25 at 1/4. A reduced pixel averages its block, so
    only voxels on the silhouette's edge change: IoU >= 0.85 at the keyed hull's surface levels
    (>= 0.8 at 1/4, where a pixel nears a voxel), centroid within half a voxel (2.5 cm; 3 cm at
    1/4, where an edge itself can move by half a voxel)."""
    cameras = camera_ring(5, radius=4.0, target=(0.0, 0.0, 1.0), focal_px=400.0, width=320, height=240)
    images = [render_studio_image(c, mannequin((-0.2, 0.0, 0.0))) for c in cameras]
    encoded = [cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes() for image in images]
    volumes = {}
    for reduction in (1, 2, 4):
        front = FrontEnd(cameras, VOLUME_MIN, VOLUME_MAX, representation_config(decode_reduction=reduction, bins=16))
        assert front.decode(encoded)[0].shape == (240 // reduction, 320 // reduction, 3)
        volumes[reduction] = front.process_encoded(encoded)
    assert FrontEnd(cameras, VOLUME_MIN, VOLUME_MAX, representation_config(bins=16)).reduction == 2
    for reduction, min_iou, max_drift in ((2, 0.85, 0.025), (4, 0.8, 0.03)):
        for level in (0.25, 0.5):
            full = volumes[1].hull.dense() >= level
            reduced = volumes[reduction].hull.dense() >= level
            assert (full & reduced).sum() / (full | reduced).sum() >= min_iou
        assert np.linalg.norm(volumes[reduction].centroid - volumes[1].centroid) < max_drift


def test_volume_pictures_are_written(capture_path, tmp_path) -> None:
    from mvvbench.volume.pictures import write_volume_pictures

    paths = write_volume_pictures(capture_path, 2, small("dft"), tmp_path)
    assert [p.name for p in paths] == ["pvh_frame2.png", "shells_frame2.png", "occupancy_frame2.png"]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
    with pytest.raises(ValueError, match="frame 99"):
        write_volume_pictures(capture_path, 99, small(), tmp_path)


def test_keyed_matte_empties_a_dull_blue_screen_so_the_centroid_follows_the_performer() -> None:
    """A lit blue screen scores ~0.4 under eq. 1 alone; over 9 views of a 6 x 4 m volume the
    product leaves ~3e-4 in each of ~400k empty voxels, which outweighs the performer and pulls
    the literal centroid towards the middle. The keyer's clip levels empty the screen."""
    volume_min, volume_max = np.array([-3.0, -2.0, 0.0]), np.array([3.0, 2.0, 2.0])
    cameras = camera_ring(9, radius=6.0, target=(0.0, 0.0, 1.0), focal_px=300.0, width=320, height=240)
    root = np.array([2.0, 0.5, 0.0])
    images = [render_studio_image(c, mannequin(tuple(root)), screen_bgr=(185, 95, 35)) for c in cameras]
    mannequin_centre = root + (0.0, 0.0, 0.95)
    errors = {}
    for black in ("auto", None):
        front = FrontEnd(cameras, volume_min, volume_max, representation_config(bins=16, key_black=black))
        centroid = front.process_mattes(front.mattes_from_images(images)).centroid
        errors[black] = np.linalg.norm(centroid[:2] - mannequin_centre[:2])
    assert errors["auto"] < 0.1
    assert errors[None] > 0.5


def _auto_worker_count(frames: int) -> int:
    from mvvbench.volume.features import _worker_count

    return _worker_count("auto", frames)


def test_auto_workers_use_the_cores_for_long_captures_and_one_process_inside_a_joblib_worker() -> None:
    from joblib import Parallel, delayed

    assert _auto_worker_count(10**6) == (os.cpu_count() or 1)
    # A loky worker's start method is 'loky': a spawned feature process could not start there.
    assert Parallel(n_jobs=2)(delayed(_auto_worker_count)(10**6) for _ in range(2)) == [1, 1]


def test_decoding_and_keying_each_view_in_turn_gives_the_mattes_of_decoded_images() -> None:
    """mattes_from_encoded (decode and key one view at a time) equals decode, then mattes_from_images, bit for bit."""
    cameras, frames = studio_frames(1)
    encoded = [cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes() for image in frames[0]]
    front = FrontEnd(cameras, VOLUME_MIN, VOLUME_MAX, representation_config(bins=16))
    expected = [view.copy() for view in front.mattes_from_images(front.decode(encoded)).views]
    got = front.mattes_from_encoded(encoded).views
    assert all(np.array_equal(g, e) for g, e in zip(got, expected))


def test_the_keyed_matte_is_eq1_gated_and_clipped() -> None:
    """keyed_blue_dominance equals eq. 1, then the dark gate, then the clip levels, step by step."""
    from mvvbench.volume.mattes import gate_dark, key_levels, keyed_blue_dominance, screen_level

    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (90, 120, 3), dtype=np.uint8)
    image[:30] = rng.integers(0, 10, (30, 120, 3))  # an unlit band: R + G + B <= 27, below the gate
    steps = gate_dark(blue_dominance(image), image, dark=30.0)
    expected = key_levels(steps.copy(), black=screen_level(steps, margin=0.05), softness=0.12)
    keyed = keyed_blue_dominance(image, dark=30.0, black="auto", softness=0.12, margin=0.05)
    assert np.array_equal(keyed, expected)
    assert np.all(keyed[:30] == 0.0)


@pytest.mark.parametrize("name", ["spatial", "dft"])
def test_the_representation_config_is_its_yaml_with_no_default_of_its_own(name) -> None:
    from dataclasses import MISSING, fields

    from mvvbench.volume.config import RepresentationConfig

    assert all(f.default is MISSING and f.default_factory is MISSING for f in fields(RepresentationConfig))
    yaml = representation(name)
    assert RepresentationConfig.from_mapping(yaml).as_mapping() == yaml
    del yaml["histogram"]["bins"]
    with pytest.raises(ValueError, match=r"representation: missing keys \['histogram.bins'\]"):
        RepresentationConfig.from_mapping(yaml)
    literal = RepresentationConfig.from_mapping({**representation(name), "matte": {**representation(name)["matte"], "key": None}})
    assert (literal.key_black, literal.key_softness) == (None, None) and literal.as_mapping()["matte"]["key"] is None


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("bins", 1, "representation.histogram.bins = 1: must be an integer >= 2"),
        ("kind", "fourier", "representation.kind = fourier: must be one of spatial, dft"),
        ("key_black", 1.0, "representation.matte.key.black = 1.0: must be auto, null or a number in [0, 1)"),
        ("decode_reduction", 3, "representation.decode.reduction = 3: must be one of auto, 1, 2, 4, 8"),
    ],
)
def test_a_representation_config_built_in_python_is_held_to_the_rules_of_checks_yaml(field, value, message) -> None:
    from mvvbench.base.config_checks import ConfigValueError

    with pytest.raises(ConfigValueError, match=re.escape(message)):
        representation_config(**{field: value})
