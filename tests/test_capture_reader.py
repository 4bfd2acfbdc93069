"""Writing a capture and reading it back: cameras, frames by index, streaming, ground truth."""

from __future__ import annotations

import cv2
import mcap.reader
import numpy as np
import pytest
from capture_support import FRAME_PERIOD_NS, metadata, rectangle_image, ring_cameras, write_small_capture

from mvvbench.capture import CaptureError, CaptureWriter, open_capture
from mvvbench.capture import format as fmt
from mvvbench.capture.validation import validate_capture


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return write_small_capture(tmp_path_factory.mktemp("cap") / "small.mcap", frames=5, cameras=3)


def test_metadata_cameras_and_frame_times_round_trip(small):
    with open_capture(small.path) as capture:
        assert capture.metadata == metadata(3)
        assert capture.frame_count == 5
        np.testing.assert_array_equal(capture.timestamps_ns, small.timestamps_ns)
        assert capture.duration_s == pytest.approx(4 * FRAME_PERIOD_NS / 1e9)
        for stored, original in zip(capture.cameras, small.cameras, strict=True):
            assert stored.name == original.name
            np.testing.assert_array_equal(stored.K, original.K)
            np.testing.assert_array_equal(stored.dist, original.dist)
            np.testing.assert_allclose(stored.R, original.R, atol=1e-12)
            np.testing.assert_allclose(stored.t, original.t, atol=1e-12)
            assert (stored.width, stored.height) == (original.width, original.height)
        np.testing.assert_array_equal(capture.skeleton.offsets, small.poses[0].bone_offsets)


def test_stored_cameras_project_and_unproject_like_opencv_with_distortion(small):
    rng = np.random.default_rng(1)
    points = rng.uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 1.8], size=(50, 3))
    with open_capture(small.path) as capture:
        for camera in capture.cameras:
            assert camera.is_distorted
            expected = cv2.projectPoints(points, cv2.Rodrigues(camera.R)[0], camera.t, camera.K, camera.dist)[0]
            pixels = camera.project(points)
            np.testing.assert_allclose(pixels, expected.reshape(-1, 2), atol=1e-9)
            depth = camera.to_camera(points)[:, 2]
            np.testing.assert_allclose(camera.unproject(pixels, depth), points, atol=1e-6)


def test_frame_by_index_returns_all_views_pose_and_label(small):
    with open_capture(small.path) as capture:
        for index in (3, 0, -1):
            frame = capture.frame(index)
            expected = index % 5
            assert frame.index == expected and frame.timestamp_ns == small.timestamps_ns[expected]
            for got, sent in zip(frame.images, small.images[expected], strict=True):
                np.testing.assert_array_equal(got, sent)  # PNG: lossless
            assert frame.pose == small.poses[expected]
            assert frame.label == small.labels[expected]
        with pytest.raises(IndexError, match="out of range"):
            capture.frame(5)


def test_frame_access_reads_only_chunks_covering_its_time(tmp_path, monkeypatch):
    small = write_small_capture(tmp_path / "chunky.mcap", frames=12, cameras=2, chunk_size=4096)
    with open_capture(small.path) as capture:
        chunks = capture.summary.chunk_indexes
        assert len(chunks) >= 6
        reads = []
        original = mcap.reader.Chunk.read

        def counting_read(stream):
            reads.append(1)
            return original(stream)

        monkeypatch.setattr(mcap.reader.Chunk, "read", staticmethod(counting_read))
        frame = capture.frame(9)
        t = small.timestamps_ns[9]
        covering = [c for c in chunks if c.message_start_time <= t <= c.message_end_time]
        assert len(reads) == len(covering) < len(chunks)
        np.testing.assert_array_equal(frame.images[1], small.images[9][1])


def test_iteration_streams_every_frame_in_order(small):
    with open_capture(small.path) as capture:
        frames = list(capture)
    assert [f.index for f in frames] == list(range(5))
    assert [f.label for f in frames] == small.labels
    np.testing.assert_array_equal(frames[2].images[0], small.images[2][0])


def test_encoded_images_are_the_stored_bytes_and_decode_at_reduced_size(small):
    with open_capture(small.path) as capture:
        encoded = capture.encoded_images(1)
        assert [data[:8] for data in encoded] == [b"\x89PNG\r\n\x1a\n"] * 3
        np.testing.assert_array_equal(cv2.imdecode(np.frombuffer(encoded[2], np.uint8), cv2.IMREAD_COLOR), small.images[1][2])
        half = capture.frame(1).decode_images(reduction=2)
        assert half[0].shape == (15, 20, 3)


def test_poses_and_labels_as_arrays(small):
    with open_capture(small.path) as capture:
        rotations, positions, roots, offsets = capture.poses()
        labels = capture.labels()
    assert rotations.shape == (5, 21, 4) and positions.shape == (5, 21, 3)
    assert roots.shape == (5, 3) and offsets.shape == (5, 21, 3)
    np.testing.assert_array_equal(rotations[4], small.poses[4].local_rotations)
    np.testing.assert_array_equal(positions[:, 0], roots)
    assert labels == small.labels


def test_capture_without_ground_truth_has_no_poses(tmp_path):
    small = write_small_capture(tmp_path / "nogt.mcap", frames=2, with_pose=False)
    with open_capture(small.path) as capture:
        assert not capture.has_poses
        assert capture.frame(0).pose is None
        with pytest.raises(CaptureError, match="2 of 2 frames have no ground-truth pose"):
            capture.poses()
        assert validate_capture(capture).ok


def test_jpeg_capture_images_equal_within_compression(tmp_path):
    small = write_small_capture(tmp_path / "jpeg.mcap", frames=2, image_format="jpeg", compression="lz4")
    with open_capture(small.path) as capture:
        assert capture.summary.chunk_indexes[0].compression == "lz4"
        image = capture.frame(1).images[0]
    assert np.abs(image.astype(int) - small.images[1][0]).mean() < 6


def test_valid_capture_validates(small):
    with open_capture(small.path) as capture:
        report = validate_capture(capture, decode_images=True)
    assert report.ok, str(report)
    assert report.frames_checked == 5


def test_digest_is_stable_and_changes_with_content(tmp_path, small):
    other = write_small_capture(tmp_path / "other.mcap", frames=5, cameras=3, with_pose=False)
    with open_capture(small.path) as a, open_capture(small.path) as b, open_capture(other.path) as c:
        assert a.digest == b.digest
        assert len(a.digest) == 64
        assert a.digest != c.digest


def test_exception_inside_writer_leaves_no_file(tmp_path):
    path = tmp_path / "broken.mcap"
    cameras = ring_cameras(2)
    with pytest.raises(RuntimeError, match="studio crashed"):
        with CaptureWriter(path, metadata=metadata(2), cameras=cameras) as writer:
            writer.write_frame(0, [rectangle_image(c, 0, 40, 30) for c in range(2)])
            raise RuntimeError("studio crashed")
    assert list(tmp_path.iterdir()) == []


def test_writer_refuses_wrong_image_count_size_and_time_order(tmp_path):
    cameras = ring_cameras(2)
    images = [rectangle_image(c, 0, 40, 30) for c in range(2)]
    with CaptureWriter(tmp_path / "x.mcap", metadata=metadata(2), cameras=cameras) as writer:
        with pytest.raises(ValueError, match="expected 2 images"):
            writer.write_frame(0, images[:1])
        with pytest.raises(ValueError, match="camera is 40x30"):
            writer.write_frame(0, [images[0], images[1][:20]])
        writer.write_frame(10, images)
        with pytest.raises(ValueError, match="must increase"):
            writer.write_frame(10, images)
    with pytest.raises(ValueError, match="camera_count is 3"):
        CaptureWriter(tmp_path / "y.mcap", metadata=metadata(3), cameras=cameras)


def test_writer_accepts_encoded_bytes(tmp_path):
    cameras = ring_cameras(2)
    images = [rectangle_image(c, 0, 40, 30) for c in range(2)]
    jpeg = cv2.imencode(".jpg", images[0])[1].tobytes()
    with CaptureWriter(tmp_path / "b.mcap", metadata=metadata(2), cameras=cameras, image_format="png") as writer:
        writer.write_frame(0, [jpeg, images[1]])
    with open_capture(tmp_path / "b.mcap") as capture:
        assert capture.encoded_images(0)[0] == jpeg
        assert capture.encoded_images(0)[1].startswith(b"\x89PNG")
        assert capture.topics[fmt.image_topic(0)] == ("foxglove.CompressedImage", 1)
