"""The format's building blocks: metadata records, pose/camera messages, image headers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from capture_support import random_poses, rectangle_image, ring_cameras
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mvvbench.capture import format as fmt
from mvvbench.capture import messages
from mvvbench.capture.camera import Camera
from mvvbench.capture.images import MAX_IMAGE_SIDE, ImageHeaderError, encode_image, read_header
from mvvbench.skeleton.joints import JOINT_NAMES, Skeleton


def test_metadata_record_round_trips_with_extras():
    meta = fmt.CaptureMetadata("rom", "mvvbench.studio", "0.1", 3, [-4, -2, 0], [4, 2, 2.5], 25, 8, "rom", {"a": "b"})
    record = meta.to_record()
    assert all(isinstance(v, str) for v in record.values())
    back = fmt.CaptureMetadata.from_record(record)
    assert back == meta
    assert back.extra == {"a": "b"}
    np.testing.assert_array_equal(back.volume_max, [4, 2, 2.5])


def test_metadata_without_seed_round_trips_as_none():
    meta = fmt.CaptureMetadata("real", "mvvbench.import", "1", None, [0, 0, 0], [1, 1, 1], 50.0, 2, "take1")
    assert fmt.CaptureMetadata.from_record(meta.to_record()).seed is None


def test_metadata_rejects_extras_that_shadow_format_keys():
    with pytest.raises(ValueError, match="clash"):
        fmt.CaptureMetadata("d", "g", "1", 0, [0, 0, 0], [1, 1, 1], 25, 1, "s", {"frame_rate": "30"})


def test_metadata_rejects_inverted_volume():
    with pytest.raises(ValueError, match="below volume_max"):
        fmt.CaptureMetadata("d", "g", "1", 0, [0, 0, 2], [1, 1, 1], 25, 1, "s")


def test_frame_pose_rejects_non_unit_quaternions_and_wrong_shapes():
    pose = random_poses(1)[0]
    with pytest.raises(ValueError, match="unit quaternions"):
        fmt.FramePose(pose.local_rotations * 2, pose.positions, pose.root_position, pose.bone_offsets)
    with pytest.raises(ValueError, match=r"positions: expected shape \(21, 3\)"):
        fmt.FramePose(pose.local_rotations, pose.positions[:20], pose.root_position, pose.bone_offsets)


def test_pose_message_carries_xyzw_and_round_trips_to_wxyz():
    pose = random_poses(2, seed=3)[1]
    message = messages.pose_message(pose, frame_index=1, timestamp_ns=40)
    hips = message.joints[0]
    w, x, y, z = pose.local_rotations[0]
    assert (hips.local_rotation.x, hips.local_rotation.y, hips.local_rotation.z, hips.local_rotation.w) == (x, y, z, w)
    assert [j.name for j in message.joints] == list(JOINT_NAMES)
    assert messages.pose_from_message(type(message).FromString(message.SerializeToString())) == pose


def test_pose_message_with_other_joints_is_refused():
    message = messages.pose_message(random_poses(1)[0], frame_index=0, timestamp_ns=0)
    message.joints[3].name = "neck_top"
    with pytest.raises(ValueError, match="21 joints"):
        messages.pose_from_message(message)


def test_skeleton_scene_draws_a_sphere_per_joint_and_a_line_per_bone():
    pose = random_poses(1)[0]
    scene = messages.skeleton_scene(pose, 0)
    entity = scene.entities[0]
    assert entity.frame_id == "world"
    assert len(entity.spheres) == 21
    assert len(entity.lines[0].points) == 2 * 20
    np.testing.assert_allclose([entity.spheres[4].pose.position.z], [pose.positions[4, 2]])


def test_skeleton_record_round_trips():
    skeleton = Skeleton.standard(1.62, limb_scale=1.1)
    back = fmt.skeleton_from_record(fmt.skeleton_to_record(skeleton))
    np.testing.assert_array_equal(back.offsets, skeleton.offsets)
    assert back.names == skeleton.names and back.parents == skeleton.parents


def test_frame_transform_is_the_camera_pose_in_the_world():
    camera = ring_cameras(3)[1]
    tf = messages.transform_message(camera, 1, 0)
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "cam1")
    np.testing.assert_allclose([tf.translation.x, tf.translation.y, tf.translation.z], camera.centre, atol=1e-12)
    camera_to_world = Rotation.from_quat([tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w])
    # The camera's optical axis (+z in its frame) points from its centre towards the target (0, 0, 1).
    forward = camera_to_world.apply([0.0, 0.0, 1.0])
    towards_target = np.array([0.0, 0.0, 1.0]) - camera.centre
    np.testing.assert_allclose(forward, towards_target / np.linalg.norm(towards_target), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    rotvec=st.tuples(*[st.floats(-3.0, 3.0)] * 3),
    centre=st.tuples(*[st.floats(-5.0, 5.0)] * 3),
    rational=st.booleans(),
)
def test_camera_messages_round_trip_extrinsics_and_intrinsics(rotvec, centre, rational):
    R = Rotation.from_rotvec(rotvec).as_matrix()
    dist = np.array([0.1, -0.05, 0.001, 0.002, 0.01, 0.003, -0.002, 0.001][: 8 if rational else 5])
    K = np.array([[500.0, 0.5, 320.0], [0.0, 505.0, 240.0], [0.0, 0.0, 1.0]])
    camera = Camera("cam2", K, dist, R, -R @ np.asarray(centre), 640, 480)
    calibration = messages.calibration_message(camera, 2, 0)
    assert calibration.distortion_model == ("rational_polynomial" if rational else "plumb_bob")
    back = messages.camera_from_messages(2, calibration, messages.transform_message(camera, 2, 0))
    np.testing.assert_allclose(back.R, camera.R, atol=1e-12)
    np.testing.assert_allclose(back.t, camera.t, atol=1e-11)
    np.testing.assert_array_equal(back.K, camera.K)
    np.testing.assert_array_equal(back.dist, camera.dist)


def test_four_distortion_coefficients_are_stored_as_plumb_bob_with_zero_k3():
    model, D = messages.distortion_model(np.array([0.1, 0.2, 0.0, 0.0]))
    assert model == "plumb_bob" and D.tolist() == [0.1, 0.2, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="5 \\(plumb_bob\\) or 8"):
        messages.distortion_model(np.zeros(12))


@pytest.mark.parametrize("image_format", ["jpeg", "png"])
def test_image_header_gives_size_without_decoding(image_format):
    data = encode_image(rectangle_image(0, 0, 37, 23), image_format)
    header = read_header(data)
    assert (header.format, header.width, header.height) == (image_format, 37, 23)


def test_progressive_jpeg_header_is_read():
    ok, buffer = cv2.imencode(".jpg", rectangle_image(1, 2, 50, 20), [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    assert ok
    assert (read_header(buffer.tobytes()).width, read_header(buffer.tobytes()).height) == (50, 20)


def test_header_of_non_image_bytes_is_an_error():
    with pytest.raises(ImageHeaderError, match="not a JPEG or PNG"):
        read_header(b"GIF89a......")
    assert MAX_IMAGE_SIDE >= 8192


def test_topic_names_map_to_camera_indices_and_schemas():
    assert fmt.camera_index("/cam12/image") == 12
    assert fmt.camera_index("/cam01/image") is None
    assert fmt.camera_index("/camera/image") is None
    assert fmt.expected_schema("/cam3/calibration") == "foxglove.CameraCalibration"
    assert fmt.expected_schema("/mocap/skeleton") == "mvvbench.SkeletonPose"
    assert fmt.expected_schema("/diagnostics") is None
