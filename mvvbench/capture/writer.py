"""Write a capture: one chunked, compressed, indexed MCAP file per sequence.

Frame i is written as messages whose ``log_time`` (and ``publish_time``) is its timestamp:
one ``/cam{c}/image`` per camera, and optionally ``/mocap/skeleton``,
``/mocap/skeleton_scene`` and ``/labels``. The static calibration (``/cam{c}/calibration``
and ``/tf``) is written once, at the first frame's timestamp. The metadata record ``mvvbench``
(and ``mvvbench.skeleton`` when a skeleton is given) is written first, so it survives a
truncation; at close the writer adds the attachment ``mvvbench.timestamps_ns`` (all frame
times, int64 little-endian) so a reader knows the frames from the summary alone.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from mcap.writer import CompressionType
from mcap_protobuf.writer import Writer as ProtobufWriter

from mvvbench.capture import format as fmt
from mvvbench.capture import messages
from mvvbench.capture.camera import Camera
from mvvbench.capture.images import checked_header, encode_image
from mvvbench.skeleton.joints import Skeleton

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


class CaptureWriter:
    """Writes frames to ``path``; a context manager.

    Writes go to a hidden temporary file beside ``path``, renamed onto ``path`` when the
    writer closes without error; an exception inside the ``with`` block deletes it, so
    ``path`` never holds a half-written capture.

    Args:
        path: the ``.mcap`` file to create (its directory must exist).
        metadata: what the capture is; ``metadata.camera_count`` must equal ``len(cameras)``.
        cameras: camera i is stored as ``cam{i}`` (topics ``/cam{i}/...``, frame ``cam{i}``),
            whatever its ``name``. Distortion must have 4, 5 or 8 coefficients.
        skeleton: the performer's skeleton when there is one for the whole file, else None.
        image_format: ``"jpeg"`` or ``"png"`` for images given as arrays.
        jpeg_quality: 0-100.
        compression: chunk compression, ``"zstd"`` or ``"lz4"``.
        chunk_size: target uncompressed chunk size in bytes (smaller: finer random access).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata: fmt.CaptureMetadata,
        cameras: Sequence[Camera],
        skeleton: Skeleton | None = None,
        image_format: str = "jpeg",
        jpeg_quality: int = 90,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
    ) -> None:
        self.path = Path(path)
        if len(cameras) != metadata.camera_count:
            raise ValueError(f"metadata.camera_count is {metadata.camera_count} but {len(cameras)} cameras were given")
        if image_format not in ("jpeg", "png"):
            raise ValueError(f"image_format must be 'jpeg' or 'png', got {image_format!r}")
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, got {compression!r}")
        for camera in cameras:
            messages.distortion_model(camera.dist)
        self.metadata = metadata
        self.cameras = list(cameras)
        self.image_format = image_format
        self.jpeg_quality = jpeg_quality
        self._timestamps: list[int] = []
        self._temp_path = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")
        self._file = open(self._temp_path, "wb")
        self._writer = ProtobufWriter(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._writer.add_metadata(fmt.METADATA_RECORD, metadata.to_record())
        if skeleton is not None:
            self._writer.add_metadata(fmt.SKELETON_RECORD, fmt.skeleton_to_record(skeleton))
        self._closed = False

    @property
    def frame_count(self) -> int:
        return len(self._timestamps)

    def write_frame(
        self,
        timestamp_ns: int,
        images: Sequence[np.ndarray | bytes],
        *,
        pose: fmt.FramePose | None = None,
        label: fmt.FrameLabel | None = None,
    ) -> None:
        """Append one frame.

        Args:
            timestamp_ns: nanoseconds since the capture start, greater than the previous frame's.
            images: one per camera, in camera order: BGR uint8 (H, W, 3) arrays of the camera's
                size, or already-encoded JPEG/PNG bytes.
            pose: the frame's ground truth, if any.
            label: the frame's pose class, performer and sequence, if any.
        """
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        timestamp_ns = int(timestamp_ns)
        if timestamp_ns < 0 or (self._timestamps and timestamp_ns <= self._timestamps[-1]):
            previous = self._timestamps[-1] if self._timestamps else None
            raise ValueError(f"frame timestamps must increase and be >= 0: got {timestamp_ns} after {previous}")
        if len(images) != len(self.cameras):
            raise ValueError(f"expected {len(self.cameras)} images (one per camera), got {len(images)}")
        index = len(self._timestamps)
        if index == 0:
            self._write_calibration(timestamp_ns)
        stamp = messages.timestamp(timestamp_ns)
        for c, (camera, image) in enumerate(zip(self.cameras, images, strict=True)):
            topic = fmt.image_topic(c)
            if isinstance(image, (bytes, bytearray, memoryview)):
                data = bytes(image)
            else:
                image = np.asarray(image)
                if image.shape[:2] != (camera.height, camera.width):
                    raise ValueError(f"{topic}, frame {index}: image is {image.shape}, camera is {camera.width}x{camera.height}")
                data = encode_image(image, self.image_format, jpeg_quality=self.jpeg_quality)
            header = checked_header(data, path=self.path, topic=topic, frame=index, expected_size=(camera.width, camera.height))
            message = CompressedImage(timestamp=stamp, frame_id=fmt.camera_frame_id(c), data=data, format=header.format)
            self._write(topic, message, timestamp_ns)
        if pose is not None:
            self._write(fmt.SKELETON_TOPIC, messages.pose_message(pose, index, timestamp_ns), timestamp_ns)
            self._write(fmt.SKELETON_SCENE_TOPIC, messages.skeleton_scene(pose, timestamp_ns), timestamp_ns)
        if label is not None:
            self._write(fmt.LABELS_TOPIC, messages.label_message(label, index), timestamp_ns)
        self._timestamps.append(timestamp_ns)

    def _write_calibration(self, timestamp_ns: int) -> None:
        for c, camera in enumerate(self.cameras):
            self._write(fmt.calibration_topic(c), messages.calibration_message(camera, c, timestamp_ns), timestamp_ns)
        for c, camera in enumerate(self.cameras):
            self._write(fmt.TF_TOPIC, messages.transform_message(camera, c, timestamp_ns), timestamp_ns)

    def _write(self, topic: str, message: object, timestamp_ns: int) -> None:
        self._writer.write_message(topic, message, log_time=timestamp_ns, publish_time=timestamp_ns)

    def close(self) -> None:
        """Write the frame-time attachment, the summary and the index, then move the file onto ``path``."""
        if self._closed:
            return
        if not self._timestamps:
            self.abort()
            raise ValueError(f"{self.path}: a capture needs at least one frame; nothing was written")
        times = np.asarray(self._timestamps, dtype="<i8")
        self._writer.add_attachment(
            create_time=0,
            log_time=int(times[0]),
            name=fmt.TIMESTAMPS_ATTACHMENT,
            media_type=fmt.TIMESTAMPS_MEDIA_TYPE,
            data=times.tobytes(),
        )
        self._writer.finish()
        self._file.close()
        os.replace(self._temp_path, self.path)
        self._closed = True

    def abort(self) -> None:
        """Discard everything written; ``path`` is left as it was."""
        if self._closed:
            return
        self._file.close()
        self._temp_path.unlink(missing_ok=True)
        self._closed = True

    def __enter__(self) -> CaptureWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
