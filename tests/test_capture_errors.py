"""Every kind of bad input gives one CaptureError naming the file and where in it."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
from capture_support import rewrite_capture, write_small_capture
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

from mvvbench.capture import CaptureError, open_capture
from mvvbench.capture.validation import validate_capture


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return write_small_capture(tmp_path_factory.mktemp("bad") / "good.mcap", frames=6, cameras=3, chunk_size=4096)


def replace_image(topic: str, log_time: int, new_data: bytes):
    def edit(message_topic: str, message_time: int, data: bytes) -> bytes | None:
        if message_topic == topic and message_time == log_time:
            image = CompressedImage.FromString(data)
            image.data = new_data
            return image.SerializeToString()
        return data

    return edit


def test_truncated_capture_names_file_and_offset(source, tmp_path):
    with open_capture(source.path) as capture:
        chunk = capture.summary.chunk_indexes[3]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(source.path.read_bytes()[: chunk.chunk_start_offset + chunk.chunk_length // 2])
    with pytest.raises(CaptureError) as caught:
        open_capture(cut)
    error = caught.value
    assert error.path == cut and error.offset == chunk.chunk_start_offset
    assert str(error).startswith(f"{cut}: byte offset {chunk.chunk_start_offset}: truncated in the data section")
    assert "CHUNK record here declares" in str(error)


def test_truncated_capture_recovers_its_intact_frames_with_a_warning(source, tmp_path):
    with open_capture(source.path) as capture:
        chunk = capture.summary.chunk_indexes[3]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(source.path.read_bytes()[: chunk.chunk_start_offset + 100])
    with pytest.warns(UserWarning, match=r"truncated.*Recovering: reading the 3 intact chunks"):
        capture = open_capture(cut, recover=True)
    with capture:
        assert capture.recovered
        assert 0 < capture.frame_count < 6
        np.testing.assert_array_equal(capture.timestamps_ns, source.timestamps_ns[: capture.frame_count])
        last = capture.frame(capture.frame_count - 1)
        np.testing.assert_array_equal(last.images[2], source.images[last.index][2])
        assert [f.index for f in capture] == list(range(capture.frame_count))
        assert capture.metadata.sequence == "seq0"
        report = validate_capture(capture)
    assert not report.ok and "damaged" in report.problems[0].message


def test_capture_whose_writer_never_finished_names_file(source, tmp_path):
    unfinished = tmp_path / "unfinished.mcap"
    rewrite_capture(source.path, unfinished, finish=False)
    with pytest.raises(CaptureError, match="the writer never finished") as caught:
        open_capture(unfinished)
    assert caught.value.offset == unfinished.stat().st_size
    assert str(unfinished) in str(caught.value)
    with pytest.warns(UserWarning, match="never finished"):
        with open_capture(unfinished, recover=True) as capture:
            assert capture.frame_count == 6
            assert capture.frame(5).pose == source.poses[5]


def test_recovery_is_never_silent(source, tmp_path):
    unfinished = tmp_path / "unfinished.mcap"
    rewrite_capture(source.path, unfinished, finish=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(UserWarning):
            open_capture(unfinished, recover=True)


def test_camera_with_images_but_no_calibration(source, tmp_path):
    target = tmp_path / "nocal.mcap"
    rewrite_capture(source.path, target, edit=lambda topic, t, data: None if topic == "/cam1/calibration" else data)
    with pytest.raises(CaptureError) as caught:
        open_capture(target)
    assert str(caught.value) == f"{target}: topic /cam1/calibration: camera cam1 has images but no calibration"


def test_frame_missing_a_view_names_topic_and_frame(source, tmp_path):
    target = tmp_path / "noview.mcap"
    t2 = source.timestamps_ns[2]
    rewrite_capture(source.path, target, edit=lambda topic, t, data: None if (topic, t) == ("/cam2/image", t2) else data)
    with open_capture(target) as capture:
        np.testing.assert_array_equal(capture.frame(1).images[2], source.images[1][2])
        with pytest.raises(CaptureError) as caught:
            capture.frame(2)
        assert caught.value.topic == "/cam2/image" and caught.value.frame == 2
        assert f"{target}: topic /cam2/image, frame 2: no image from camera cam2" in str(caught.value)
        assert "missing a view" in str(caught.value)
        report = validate_capture(capture)
    assert not report.ok
    assert [(p.topic, p.frame) for p in report.problems] == [("/cam2/image", 2)]


def test_unknown_schema_on_a_format_topic(source, tmp_path):
    target = tmp_path / "schema.mcap"
    rewrite_capture(source.path, target, schema_names={"/cam0/image": "acme.Picture"})
    with pytest.raises(CaptureError) as caught:
        open_capture(target)
    assert caught.value.topic == "/cam0/image"
    assert "unknown schema 'acme.Picture'" in str(caught.value)
    assert "must carry protobuf foxglove.CompressedImage" in str(caught.value)


def test_bytes_that_are_not_an_image(source, tmp_path):
    target = tmp_path / "notimage.mcap"
    rewrite_capture(source.path, target, edit=replace_image("/cam1/image", source.timestamps_ns[1], b"hello, world"))
    with open_capture(target) as capture:
        frame = capture.frame(1)
        with pytest.raises(CaptureError) as caught:
            frame.images
        report = validate_capture(capture)
    assert str(caught.value).startswith(f"{target}: topic /cam1/image, frame 1: image bytes are not an image")
    assert "b'hello, w'" in str(caught.value)
    assert [(p.topic, p.frame) for p in report.problems] == [("/cam1/image", 1)]


def test_image_header_with_absurd_dimensions_is_refused_before_decoding(source, tmp_path):
    with open_capture(source.path) as capture:
        png = capture.encoded_images(0)[0]
    huge = png[:16] + struct.pack(">II", 200_000, 150_000) + png[24:]
    target = tmp_path / "huge.mcap"
    rewrite_capture(source.path, target, edit=replace_image("/cam0/image", source.timestamps_ns[4], huge))
    with open_capture(target) as capture:
        with pytest.raises(CaptureError) as caught:
            capture.frame(4).decode_images(reduction=2)
        report = validate_capture(capture, decode_images=True)
    assert caught.value.topic == "/cam0/image" and caught.value.frame == 4
    assert "png header declares an absurd size 200000x150000" in str(caught.value)
    assert "absurd size" in report.problems[0].message


def test_image_of_the_wrong_size_for_its_calibration(source, tmp_path):
    with open_capture(source.path) as capture:
        png = capture.encoded_images(0)[0]
    wrong = png[:16] + struct.pack(">II", 41, 30) + png[24:]
    target = tmp_path / "wrong.mcap"
    rewrite_capture(source.path, target, edit=replace_image("/cam0/image", source.timestamps_ns[0], wrong))
    with open_capture(target) as capture, pytest.raises(CaptureError, match="41x30 but the camera is calibrated for 40x30"):
        capture.frame(0).images


def test_a_file_that_is_not_mcap(tmp_path):
    target = tmp_path / "notes.mcap"
    target.write_text("just some text, long enough to look like something")
    with pytest.raises(CaptureError, match=r"notes.mcap: byte offset 0: not an MCAP file"):
        open_capture(target)


def test_a_missing_file(tmp_path):
    with pytest.raises(CaptureError, match="cannot open"):
        open_capture(tmp_path / "absent.mcap")


def test_camera_without_extrinsics(source, tmp_path):
    def drop_cam1_transform(topic: str, t: int, data: bytes) -> bytes | None:
        if topic == "/tf" and FrameTransform.FromString(data).child_frame_id == "cam1":
            return None
        return data

    target = tmp_path / "notf.mcap"
    rewrite_capture(source.path, target, edit=drop_cam1_transform)
    with pytest.raises(CaptureError) as caught:
        open_capture(target)
    assert str(caught.value) == f"{target}: topic /tf: camera cam1 has no extrinsics (no transform world -> cam1)"


def test_capture_without_its_metadata_record(source, tmp_path):
    target = tmp_path / "nometa.mcap"
    rewrite_capture(source.path, target, keep_metadata=False)
    with pytest.raises(CaptureError, match="no MCAP metadata record named 'mvvbench'"):
        open_capture(target)
