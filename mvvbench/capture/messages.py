"""Conversions between mvvbench's types and the capture's protobuf messages, both ways.

This is the only place where quaternions change order: our arrays are wxyz, the messages
(``foxglove.Quaternion``, ``mvvbench.Joint.local_rotation``) are x, y, z, w.

Extrinsics: a ``Camera`` holds world-to-camera ``(R, t)`` (``x_cam = R x_world + t``). Foxglove
reads a ``FrameTransform`` (parent ``world``, child ``cam{i}``) as the pose of the child frame in
the parent, so the message carries the camera-to-world transform: ``translation`` = the camera
centre ``-R.T @ t`` (world metres) and ``rotation`` = ``R.T`` as a quaternion (x, y, z, w). The
reader inverts it: ``R = rotation_matrix.T``, ``t = -R @ translation``.
"""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from scipy.spatial.transform import Rotation

from mvvbench.capture import format as fmt
from mvvbench.capture.camera import Camera
from mvvbench.capture.schemas import FrameLabelMessage, SkeletonPose
from mvvbench.skeleton.joints import JOINT_NAMES, PARENTS

_DISTORTION_MODELS = {5: "plumb_bob", 8: "rational_polynomial"}
_JOINT_RADIUS_M = 0.04
_JOINT_COLOUR = Color(r=1.0, g=0.55, b=0.1, a=1.0)
_BONE_COLOUR = Color(r=0.2, g=0.9, b=0.3, a=1.0)


def timestamp(timestamp_ns: int) -> Timestamp:
    seconds, nanos = divmod(int(timestamp_ns), 1_000_000_000)
    return Timestamp(seconds=seconds, nanos=nanos)


def _vector3(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _array3(v: Vector3) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def _quaternion_xyzw(q_wxyz: np.ndarray) -> Quaternion:
    return Quaternion(x=float(q_wxyz[1]), y=float(q_wxyz[2]), z=float(q_wxyz[3]), w=float(q_wxyz[0]))


def _wxyz(q: Quaternion) -> np.ndarray:
    return np.array([q.w, q.x, q.y, q.z])


def distortion_model(dist: np.ndarray) -> tuple[str, np.ndarray]:
    """OpenCV coefficients -> (Foxglove distortion model name, D). 4 coefficients gain k3 = 0."""
    dist = np.asarray(dist, dtype=np.float64).reshape(-1)
    if dist.size == 4:
        dist = np.append(dist, 0.0)
    if dist.size not in _DISTORTION_MODELS:
        raise ValueError(
            f"Foxglove's CameraCalibration holds 5 (plumb_bob) or 8 (rational_polynomial) distortion"
            f" coefficients; this camera has {dist.size}"
        )
    return _DISTORTION_MODELS[dist.size], dist


def calibration_message(camera: Camera, index: int, timestamp_ns: int) -> CameraCalibration:
    """Intrinsics of camera ``index``: K (3x3 row-major), D, R = I, P = [K | 0], image size."""
    model, D = distortion_model(camera.dist)
    P = np.concatenate([camera.K, np.zeros((3, 1))], axis=1)
    return CameraCalibration(
        timestamp=timestamp(timestamp_ns),
        frame_id=fmt.camera_frame_id(index),
        width=camera.width,
        height=camera.height,
        distortion_model=model,
        D=D.tolist(),
        K=camera.K.reshape(-1).tolist(),
        R=np.eye(3).reshape(-1).tolist(),
        P=P.reshape(-1).tolist(),
    )


def transform_message(camera: Camera, index: int, timestamp_ns: int) -> FrameTransform:
    """The camera's pose in the world (camera-to-world), see the module docstring."""
    x, y, z, w = Rotation.from_matrix(camera.R.T).as_quat()
    return FrameTransform(
        timestamp=timestamp(timestamp_ns),
        parent_frame_id=fmt.WORLD_FRAME,
        child_frame_id=fmt.camera_frame_id(index),
        translation=_vector3(camera.centre),
        rotation=Quaternion(x=x, y=y, z=z, w=w),
    )


def camera_from_messages(index: int, calibration: CameraCalibration, transform: FrameTransform) -> Camera:
    """Inverse of ``calibration_message`` and ``transform_message``; raises ValueError when malformed."""
    if len(calibration.K) != 9:
        raise ValueError(f"K has {len(calibration.K)} values, expected 9")
    expected = {v: k for k, v in _DISTORTION_MODELS.items()}.get(calibration.distortion_model)
    if expected is None:
        raise ValueError(f"distortion model {calibration.distortion_model!r} is not plumb_bob or rational_polynomial")
    if len(calibration.D) != expected:
        raise ValueError(f"{calibration.distortion_model} takes {expected} coefficients, D has {len(calibration.D)}")
    if transform.parent_frame_id != fmt.WORLD_FRAME:
        raise ValueError(f"transform parent is {transform.parent_frame_id!r}, expected {fmt.WORLD_FRAME!r}")
    q = transform.rotation
    camera_to_world = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    R = camera_to_world.T
    t = -R @ _array3(transform.translation)
    return Camera(
        fmt.camera_frame_id(index),
        np.asarray(calibration.K, dtype=np.float64).reshape(3, 3),
        np.asarray(calibration.D, dtype=np.float64),
        R,
        t,
        int(calibration.width),
        int(calibration.height),
    )


def pose_message(pose: fmt.FramePose, frame_index: int, timestamp_ns: int) -> SkeletonPose:
    message = SkeletonPose(
        frame_index=frame_index,
        timestamp=timestamp(timestamp_ns),
        frame_id=fmt.WORLD_FRAME,
        root_position=_vector3(pose.root_position),
    )
    for j, (name, parent) in enumerate(zip(JOINT_NAMES, PARENTS, strict=True)):
        message.joints.add(
            name=name,
            parent=parent,
            offset=_vector3(pose.bone_offsets[j]),
            local_rotation=_quaternion_xyzw(pose.local_rotations[j]),
            position=_vector3(pose.positions[j]),
        )
    return message


def pose_from_message(message: SkeletonPose) -> fmt.FramePose:
    """Inverse of ``pose_message``; raises ValueError when the joints are not the 21 of JOINT_NAMES."""
    names = tuple(j.name for j in message.joints)
    if names != JOINT_NAMES:
        raise ValueError(f"joints {list(names)} are not mvvbench's 21 joints in order")
    parents = tuple(j.parent for j in message.joints)
    if parents != PARENTS:
        raise ValueError(f"joint parents {list(parents)} differ from the 21-joint hierarchy {list(PARENTS)}")
    return fmt.FramePose(
        local_rotations=np.array([_wxyz(j.local_rotation) for j in message.joints]),
        positions=np.array([_array3(j.position) for j in message.joints]),
        root_position=_array3(message.root_position),
        bone_offsets=np.array([_array3(j.offset) for j in message.joints]),
    )


def skeleton_scene(pose: fmt.FramePose, timestamp_ns: int) -> SceneUpdate:
    """A Foxglove 3D-panel drawing of the pose: a sphere per joint, a line per bone, frame ``world``."""
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    spheres = [
        SpherePrimitive(
            pose=Pose(position=_vector3(p), orientation=identity),
            size=Vector3(x=_JOINT_RADIUS_M * 2, y=_JOINT_RADIUS_M * 2, z=_JOINT_RADIUS_M * 2),
            color=_JOINT_COLOUR,
        )
        for p in pose.positions
    ]
    points = []
    for j, parent in enumerate(PARENTS):
        if parent >= 0:
            for k in (parent, j):
                x, y, z = pose.positions[k]
                points.append(Point3(x=float(x), y=float(y), z=float(z)))
    bones = LinePrimitive(
        type=LinePrimitive.Type.LINE_LIST,
        pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=identity),
        thickness=0.02,
        points=points,
        color=_BONE_COLOUR,
    )
    entity = SceneEntity(
        timestamp=timestamp(timestamp_ns),
        frame_id=fmt.WORLD_FRAME,
        id="skeleton",
        spheres=spheres,
        lines=[bones],
    )
    return SceneUpdate(entities=[entity])


def label_message(label: fmt.FrameLabel, frame_index: int) -> FrameLabelMessage:
    return FrameLabelMessage(
        frame_index=frame_index,
        pose_class=int(label.pose_class),
        pose_name=label.pose_name,
        performer=label.performer,
        sequence=label.sequence,
    )


def label_from_message(message: FrameLabelMessage) -> fmt.FrameLabel:
    return fmt.FrameLabel(
        pose_class=int(message.pose_class),
        pose_name=message.pose_name,
        performer=message.performer,
        sequence=message.sequence,
    )
