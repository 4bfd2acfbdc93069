"""Import of real captures: export a capture to videos/images + calibration + BVH, import it back."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from capture_support import random_poses, write_small_capture
from config_support import compose_config

from mvvbench.capture import CaptureError, open_capture
from mvvbench.capture.export import export_capture
from mvvbench.capture.importers import cli
from mvvbench.capture.importers.calibration import load_calibration, write_json
from mvvbench.capture.importers.frame_size import SizeFit, scaled_camera
from mvvbench.capture.importers.importer import GroundTruthSource, ImportSpec, import_capture
from mvvbench.capture.validation import validate_capture
from mvvbench.skeleton.bvh_writer import save_bvh
from mvvbench.skeleton.joints import Skeleton
from mvvbench.skeleton.motion import MotionClip


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return write_small_capture(tmp_path_factory.mktemp("src") / "source.mcap", frames=5, cameras=3)


def assert_same_cameras(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.K, y.K)
        np.testing.assert_array_equal(x.dist, y.dist)
        np.testing.assert_allclose(x.R, y.R, atol=1e-12)
        np.testing.assert_allclose(x.t, y.t, atol=1e-12)
        assert (x.width, x.height) == (y.width, y.height)


def _configured(overrides: list[str]) -> ImportSpec:
    """``conf/import.yaml`` as ``mvvbench import`` reads it (``cli.spec_from_config``), paths to be replaced."""
    return cli.spec_from_config(compose_config("import", ["output=unset.mcap", "views=[unset]", "calibration=unset.json", *overrides]))


def import_spec(**fields) -> ImportSpec:
    """The ImportSpec of ``conf/import.yaml``'s defaults (no BVH), ``fields`` replaced."""
    return replace(_configured([]), **fields)


def ground_truth(path: Path, **fields) -> GroundTruthSource:
    """The ``bvh`` section of ``conf/import.yaml`` for the BVH at ``path``, ``fields`` replaced."""
    return replace(_configured([f"bvh.path={path}"]).ground_truth, **fields)


def size_fit(mode: str, **fields) -> SizeFit:
    """``size_mismatch=mode``, the other ``size_*`` options ``conf/import.yaml``'s unless given."""
    return replace(_configured([]).size_fit, mode=mode, **fields)


def import_back(exported: Path, output: Path, calibration: str, views: list[Path], **changes) -> Path:
    fields = dict(
        output=output,
        views=views,
        calibration=exported / calibration,
        frame_rate=25.0,
        ground_truth=ground_truth(exported / "ground_truth.bvh", joint_map="mvvbench"),
        performer="p0",
        progress=False,
    )
    return import_capture(import_spec(**{**fields, **changes}))


def test_image_folders_and_json_calibration_round_trip_exactly(source, tmp_path):
    exported = export_capture(source.path, tmp_path / "layout", calibration_format="json")
    imported = import_back(exported, tmp_path / "back.mcap", "calibration.json", [exported / f"cam{c}" for c in range(3)])
    with open_capture(source.path) as original, open_capture(imported) as back:
        assert_same_cameras(original.cameras, back.cameras)
        assert back.frame_count == 5
        np.testing.assert_array_equal(back.timestamps_ns, np.arange(5) * 40_000_000)
        for k in range(5):
            assert back.encoded_images(k) == original.encoded_images(k)
        for ours, theirs in zip(original.poses(), back.poses(), strict=True):
            np.testing.assert_allclose(ours, theirs, atol=1e-6)  # BVH stores 6 decimals (cm, degrees)
        assert {label.performer for label in back.labels()} == {"p0"}
        assert back.metadata.generator == "mvvbench.import" and back.metadata.seed is None
        assert validate_capture(back).ok


def test_videos_and_opencv_calibration_round_trip_within_compression(source, tmp_path):
    exported = export_capture(source.path, tmp_path / "layout", calibration_format="opencv", views="video")
    spec_views = [exported / f"cam{c}.avi" for c in range(3)]
    imported = import_back(exported, tmp_path / "back.mcap", "calibration.yaml", spec_views, frame_rate=None, image_format="png")
    with open_capture(imported) as back:
        assert back.metadata.frame_rate == pytest.approx(25.0)
        assert_same_cameras(source.cameras, back.cameras)
        for k in (0, 4):
            for c in range(3):
                difference = np.abs(back.frame(k).images[c].astype(int) - source.images[k][c])
                assert difference.mean() < 8, (k, c)


def test_bvh_time_offset_and_rate_conversion_pick_the_right_instants(tmp_path, source):
    # A 50 Hz clip whose odd frames are the slerp midpoints of their neighbours: a 25 Hz video
    # offset by one 50 Hz frame must land on the odd frames.
    poses = random_poses(9, seed=5)
    skeleton = Skeleton(poses[0].bone_offsets)
    clip = MotionClip(skeleton, np.stack([p.local_rotations for p in poses]), np.stack([p.root_position for p in poses]), 50.0)
    save_bvh(tmp_path / "gt.bvh", clip)
    exported = export_capture(source.path, tmp_path / "layout")
    spec = import_spec(
        output=tmp_path / "offset.mcap",
        views=[exported / f"cam{c}" for c in range(3)],
        calibration=exported / "calibration.json",
        frame_rate=25.0,
        ground_truth=ground_truth(tmp_path / "gt.bvh", joint_map="mvvbench", time_offset_s=0.02),
        max_frames=4,
        progress=False,
    )
    with open_capture(import_capture(spec)) as imported:
        rotations, positions, roots, _ = imported.poses()
    expected = [1, 3, 5, 7]
    np.testing.assert_allclose(roots, clip.root_positions[expected], atol=1e-6)
    np.testing.assert_allclose(positions, clip.positions()[expected], atol=1e-5)


def test_frames_outside_the_bvh_span_are_an_error_or_dropped(tmp_path, source):
    poses = random_poses(3, seed=2)
    clip = MotionClip(
        Skeleton(poses[0].bone_offsets), np.stack([p.local_rotations for p in poses]), np.stack([p.root_position for p in poses]), 25.0
    )
    save_bvh(tmp_path / "short.bvh", clip)
    exported = export_capture(source.path, tmp_path / "layout")
    spec = dict(
        views=[exported / f"cam{c}" for c in range(3)],
        calibration=exported / "calibration.json",
        frame_rate=25.0,
        progress=False,
    )
    with pytest.raises(CaptureError, match="2 video frames fall outside the BVH's time span"):
        import_capture(
            import_spec(output=tmp_path / "a.mcap", ground_truth=ground_truth(tmp_path / "short.bvh", joint_map="mvvbench"), **spec)
        )
    dropping = ground_truth(tmp_path / "short.bvh", joint_map="mvvbench", outside="drop")
    with pytest.warns(UserWarning, match="dropped"):
        path = import_capture(import_spec(output=tmp_path / "b.mcap", ground_truth=dropping, **spec))
    with open_capture(path) as capture:
        assert capture.frame_count == 3


def test_import_refuses_mismatched_views(tmp_path, source):
    exported = export_capture(source.path, tmp_path / "layout")
    (exported / "cam2" / "000004.png").unlink()
    base = dict(calibration=exported / "calibration.json", frame_rate=25.0, progress=False)
    with pytest.raises(CaptureError, match="2 views for 3 calibrated cameras"):
        import_capture(import_spec(output=tmp_path / "x.mcap", views=[exported / "cam0", exported / "cam1"], **base))
    with pytest.raises(CaptureError, match=r"different lengths \(cam0: 5, cam1: 5, cam2: 4\)"):
        import_capture(import_spec(output=tmp_path / "x.mcap", views=[exported / f"cam{c}" for c in range(3)], **base))
    with pytest.raises(CaptureError, match="image folders carry no frame rate"):
        import_capture(
            import_spec(
                output=tmp_path / "x.mcap",
                views=[exported / f"cam{c}" for c in range(3)],
                calibration=base["calibration"],
                max_frames=4,
                progress=False,
            )
        )
    assert not (tmp_path / "x.mcap").exists()


QCA = """<QTM_Parameters_Ver_1.25><calibration><cameras>
<camera active="1" serial="101" model="Miqus Video" viewrotation="0">
 <fov_video left="0" top="0" right="639" bottom="479"/>
 <transform x="1000" y="2000" z="3000" r11="1" r12="0" r13="0" r21="0" r22="1" r23="0" r31="0" r32="0" r33="1"/>
 <intrinsic focallength="8" sensorMinU="0" sensorMaxU="40959" sensorMinV="0" sensorMaxV="30719"
  focalLengthU="64000" focalLengthV="64640" centerPointU="20480" centerPointV="15360" skew="0"
  radialDistortion1="-0.05" radialDistortion2="0.01" radialDistortion3="0.002"
  tangentalDistortion1="0.0006" tangentalDistortion2="-0.0004"/>
</camera>
<camera active="0" serial="102"><transform/><intrinsic/></camera>
<camera active="1" serial="103" viewrotation="0">
 <fov_video left="64" top="32" right="703" bottom="511"/>
 <transform x="0" y="-3000" z="1500" r11="1" r12="0" r13="0" r21="0" r22="0.0000001" r23="1" r31="0" r32="-1" r33="0"/>
 <intrinsic sensorMinU="0" sensorMaxU="49151" sensorMinV="0" sensorMaxV="36863"
  focalLengthU="64000" focalLengthV="64000" centerPointU="24576" centerPointV="17408" skew="0"
  radialDistortion1="0" radialDistortion2="0" radialDistortion3="0" tangentalDistortion1="0" tangentalDistortion2="0"/>
</camera>
</cameras></calibration></QTM_Parameters_Ver_1.25>"""


def test_qualisys_calibration_gives_opencv_cameras(tmp_path):
    path = tmp_path / "studio.qca.txt"
    path.write_text(QCA)
    first, second = load_calibration(path)
    assert (first.name, first.width, first.height) == ("cam0", 640, 480)
    np.testing.assert_allclose(first.K, [[1000, 0, 320], [0, 1010, 240], [0, 0, 1]])
    np.testing.assert_allclose(first.dist, [-0.05, 0.01, 0.0006, -0.0004, 0.002])
    np.testing.assert_allclose(first.centre, [1.0, 2.0, 3.0], atol=1e-12)
    # Identity rows: a Qualisys camera looks along its -z, so this one looks straight down.
    below = np.array([[1.0, 2.0, 2.0]])
    np.testing.assert_allclose(first.project(below), [[320, 240]], atol=1e-9)
    assert first.project(below + [0.1, 0, 0])[0, 0] > 320  # world +x is image right
    assert first.project(below + [0, 0.1, 0])[0, 1] < 240  # world +y is image up
    # The second camera (the inactive one is skipped) stands at y = -3 m looking towards +y,
    # with a video window offset by (64, 32) pixels from the sensor's corner.
    assert (second.name, second.width, second.height) == ("cam1", 640, 480)
    np.testing.assert_allclose(second.K[:2, 2], [384 - 64, 272 - 32])
    np.testing.assert_allclose(second.project(np.array([[0.0, 0.0, 1.5]])), [[320, 240]], atol=1e-4)
    assert second.project(np.array([[0.0, 0.0, 1.7]]))[0, 1] < 240  # world up is image up
    assert second.project(np.array([[0.2, 0.0, 1.5]]))[0, 0] > 320  # facing +y, world +x is image right


def test_qualisys_camera_without_intrinsics_is_named(tmp_path):
    path = tmp_path / "broken.qca.txt"
    path.write_text('<calibration><cameras><camera serial="7"><transform x="0"/></camera></cameras></calibration>')
    with pytest.raises(CaptureError, match="Qualisys camera 7 lacks"):
        load_calibration(path)


def test_import_command_runs_from_the_hydra_config(tmp_path, source, compose_config):
    exported = export_capture(source.path, tmp_path / "layout")
    overrides = [
        f"output={tmp_path / 'cli.mcap'}",
        f"views=[{','.join(str(exported / f'cam{c}') for c in range(3))}]",
        f"calibration={exported / 'calibration.json'}",
        "frame_rate=25",
        f"bvh.path={exported / 'ground_truth.bvh'}",
        "bvh.joint_map=mvvbench",
        "metadata.dataset=studio_take",
        "progress=false",
        "profile=smoke",
    ]
    path = cli.run(compose_config("import", overrides))
    with open_capture(path) as capture:
        assert capture.metadata.dataset == "studio_take" and capture.metadata.sequence == "cli"
        assert capture.frame_count == 5 and capture.has_poses


# --- views whose frames are not the calibrated size (mvvbench/capture/importers/frame_size.py)


def recalibrated(exported: Path, cameras, name: str) -> Path:
    """A JSON calibration of ``cameras`` next to the exported views."""
    return write_json(exported / name, cameras)


def test_a_view_of_another_size_is_refused_naming_the_option(source, tmp_path):
    exported = export_capture(source.path, tmp_path / "layout")
    taller = [replace(c, height=c.height + 2) for c in source.cameras]  # 40x32: codec padding in the calibration
    recalibrated(exported, taller, "tall.json")
    views = [exported / f"cam{c}" for c in range(3)]
    with pytest.raises(CaptureError, match=r"frames are 40x30 but the calibration of cam0 says 40x32; set size_mismatch=pad"):
        import_back(exported, tmp_path / "x.mcap", "tall.json", views)
    narrower = [replace(c, width=c.width - 4) for c in source.cameras]
    recalibrated(exported, narrower, "narrow.json")
    with pytest.raises(CaptureError, match=r"size_mismatch=pad cannot fit them: frames are 40x30 .* set size_mismatch=crop"):
        import_back(exported, tmp_path / "x.mcap", "narrow.json", views, size_fit=size_fit("pad"))
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize(("anchor", "fill", "top"), [("top_left", "replicate", 0), ("centre", "black", 4)])
def test_pad_fills_frames_to_the_calibrated_size_and_keeps_K(source, tmp_path, anchor, fill, top):
    exported = export_capture(source.path, tmp_path / "layout")
    recalibrated(exported, [replace(c, height=c.height + 8) for c in source.cameras], "tall.json")  # 30 -> 38 rows
    imported = import_back(
        exported,
        tmp_path / "pad.mcap",
        "tall.json",
        [exported / f"cam{c}" for c in range(3)],
        size_fit=size_fit("pad", anchor=anchor, pad=fill),
        image_format="png",
    )
    with open_capture(imported) as back:
        for theirs, ours in zip(source.cameras, back.cameras, strict=True):
            np.testing.assert_array_equal(ours.K, theirs.K)
            assert (ours.width, ours.height) == (40, 38)
        for k in (0, 4):
            for c, image in enumerate(back.frame(k).images):
                original = source.images[k][c]
                np.testing.assert_array_equal(image[top : top + 30], original)  # PNG: lossless
                band = np.concatenate([image[:top], image[top + 30 :]])
                expected = original[[-1]] if fill == "replicate" else 0  # top_left pads below the last row
                np.testing.assert_array_equal(band, np.broadcast_to(expected, band.shape))


@pytest.mark.parametrize(("anchor", "top", "left"), [("top_left", 0, 0), ("centre", 3, 2)])
def test_crop_cuts_frames_to_the_calibrated_size_and_keeps_K(source, tmp_path, anchor, top, left):
    exported = export_capture(source.path, tmp_path / "layout")
    smaller = [replace(c, width=c.width - 4, height=c.height - 6) for c in source.cameras]
    recalibrated(exported, smaller, "small.json")
    imported = import_back(
        exported,
        tmp_path / "crop.mcap",
        "small.json",
        [exported / f"cam{c}" for c in range(3)],
        size_fit=size_fit("crop", anchor=anchor),
        image_format="png",
    )
    with open_capture(imported) as back:
        assert_same_cameras(smaller, back.cameras)
        for k in (0, 4):
            for c, image in enumerate(back.frame(k).images):
                np.testing.assert_array_equal(image, source.images[k][c][top : top + 24, left : left + 36])


def test_scale_resizes_the_intrinsics_to_the_video(source, tmp_path):
    # A half-size calibration whose K, resized by 2, is the cameras' own: scale must give it back,
    # and a point must project to s (x + 0.5) - 0.5 of where the half-size camera puts it.
    exported = export_capture(source.path, tmp_path / "layout", views="video")
    half = [scaled_camera(c, c.width // 2, c.height // 2) for c in source.cameras]
    recalibrated(exported, half, "half.json")
    views = [exported / f"cam{c}.avi" for c in range(3)]
    imported = import_back(exported, tmp_path / "scaled.mcap", "half.json", views, frame_rate=None, size_fit=size_fit("scale"))
    points = np.array([[0.1, -0.2, 1.0], [0.3, 0.2, 1.4]])
    with open_capture(imported) as back:
        for theirs, small, ours in zip(source.cameras, half, back.cameras, strict=True):
            np.testing.assert_allclose(ours.K, theirs.K, atol=1e-12)
            assert (ours.width, ours.height) == (40, 30)
            np.testing.assert_allclose(ours.project(points), 2 * (small.project(points) + 0.5) - 0.5, atol=1e-9)
        assert back.frame(0).images[0].shape == (30, 40, 3)


def test_size_options_come_from_the_hydra_config(tmp_path, source, compose_config):
    exported = export_capture(source.path, tmp_path / "layout")
    recalibrated(exported, [replace(c, height=c.height + 2) for c in source.cameras], "tall.json")
    overrides = [
        f"output={tmp_path / 'cli.mcap'}",
        f"views=[{','.join(str(exported / f'cam{c}') for c in range(3))}]",
        f"calibration={exported / 'tall.json'}",
        "frame_rate=25",
        "progress=false",
        "profile=smoke",
        "size_mismatch=pad",
        "size_anchor=centre",
        "size_pad=black",
    ]
    spec = cli.spec_from_config(compose_config("import", overrides))
    assert spec.size_fit == SizeFit("pad", anchor="centre", pad="black")
    with pytest.raises(ValueError, match="size_mismatch must be one of refuse|scale|crop|pad, got 'stretch'"):
        SizeFit("stretch", anchor="top_left", pad="replicate")


def test_conf_import_yaml_holds_every_default_of_the_import():
    from dataclasses import MISSING, fields

    for cls in (ImportSpec, GroundTruthSource, SizeFit):
        assert all(f.default is MISSING and f.default_factory is MISSING for f in fields(cls)), cls.__name__
    cfg = compose_config("import", ["output=x.mcap", "views=[cam0]", "calibration=c.json", "bvh.path=gt.bvh"])
    spec = cli.spec_from_config(cfg)
    assert (spec.jpeg_quality, spec.size_fit.pad, spec.ground_truth.outside) == (cfg.jpeg_quality, cfg.size_pad, cfg.bvh.outside)
