"""Protobuf classes of the format's own messages, built at import time without a protoc step.

The file ``mvvbench/capture.proto`` is declared here as a ``FileDescriptorProto`` and added to
protobuf's default descriptor pool; ``mcap-protobuf-support`` embeds it (with its foxglove
dependencies) in every capture, so Foxglove and other readers decode it from the file. The
equivalent ``.proto`` text is in ``datasets/README.md``::

    message Joint {
      string name = 1;                     // JOINT_NAMES[j]
      int32 parent = 2;                    // parent joint index, -1 for the root
      foxglove.Vector3 offset = 3;         // rest-pose offset from the parent, parent frame, m
      foxglove.Quaternion local_rotation = 4;  // relative to the parent, x y z w
      foxglove.Vector3 position = 5;       // global position, world frame, m
    }
    message SkeletonPose {
      uint64 frame_index = 1;
      google.protobuf.Timestamp timestamp = 2;   // since the capture start
      string frame_id = 3;                        // "world"
      foxglove.Vector3 root_position = 4;         // hips, world frame, m
      repeated Joint joints = 5;                  // in JOINT_NAMES order
    }
    message FrameLabel {
      uint64 frame_index = 1;
      int32 pose_class = 2;                       // -1 = none
      string pose_name = 3;
      string performer = 4;
      string sequence = 5;
    }
"""

from __future__ import annotations

from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Quaternion_pb2 import DESCRIPTOR as _QUATERNION_FILE
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import DESCRIPTOR as _VECTOR3_FILE
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

from mvvbench.capture import format as fmt

PROTO_FILE = "mvvbench/capture.proto"
_F = descriptor_pb2.FieldDescriptorProto


def _field(name: str, number: int, kind: int, type_name: str = "", *, repeated: bool = False) -> _F:
    field = _F(
        name=name,
        number=number,
        type=kind,
        label=_F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL,
        json_name="".join(w if i == 0 else w.capitalize() for i, w in enumerate(name.split("_"))),
    )
    if type_name:
        field.type_name = type_name
    return field


def _file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    vector3, quaternion = ".foxglove.Vector3", ".foxglove.Quaternion"
    msg = _F.TYPE_MESSAGE
    joint = descriptor_pb2.DescriptorProto(
        name="Joint",
        field=[
            _field("name", 1, _F.TYPE_STRING),
            _field("parent", 2, _F.TYPE_INT32),
            _field("offset", 3, msg, vector3),
            _field("local_rotation", 4, msg, quaternion),
            _field("position", 5, msg, vector3),
        ],
    )
    pose = descriptor_pb2.DescriptorProto(
        name="SkeletonPose",
        field=[
            _field("frame_index", 1, _F.TYPE_UINT64),
            _field("timestamp", 2, msg, ".google.protobuf.Timestamp"),
            _field("frame_id", 3, _F.TYPE_STRING),
            _field("root_position", 4, msg, vector3),
            _field("joints", 5, msg, ".mvvbench.Joint", repeated=True),
        ],
    )
    label = descriptor_pb2.DescriptorProto(
        name="FrameLabel",
        field=[
            _field("frame_index", 1, _F.TYPE_UINT64),
            _field("pose_class", 2, _F.TYPE_INT32),
            _field("pose_name", 3, _F.TYPE_STRING),
            _field("performer", 4, _F.TYPE_STRING),
            _field("sequence", 5, _F.TYPE_STRING),
        ],
    )
    return descriptor_pb2.FileDescriptorProto(
        name=PROTO_FILE,
        package="mvvbench",
        syntax="proto3",
        dependency=[_VECTOR3_FILE.name, _QUATERNION_FILE.name, timestamp_pb2.DESCRIPTOR.name],
        message_type=[joint, pose, label],
    )


def _build() -> tuple[type, type]:
    pool = descriptor_pool.Default()
    try:
        pool.FindFileByName(PROTO_FILE)
    except KeyError:
        pool.Add(_file_descriptor())
    return (
        message_factory.GetMessageClass(pool.FindMessageTypeByName(fmt.SCHEMA_SKELETON_POSE)),
        message_factory.GetMessageClass(pool.FindMessageTypeByName(fmt.SCHEMA_FRAME_LABEL)),
    )


SkeletonPose, FrameLabelMessage = _build()

MESSAGE_CLASSES: dict[str, type] = {
    fmt.SCHEMA_COMPRESSED_IMAGE: CompressedImage,
    fmt.SCHEMA_CAMERA_CALIBRATION: CameraCalibration,
    fmt.SCHEMA_FRAME_TRANSFORM: FrameTransform,
    fmt.SCHEMA_SCENE_UPDATE: SceneUpdate,
    fmt.SCHEMA_SKELETON_POSE: SkeletonPose,
    fmt.SCHEMA_FRAME_LABEL: FrameLabelMessage,
}
"""Schema name -> the protobuf class that decodes it."""
