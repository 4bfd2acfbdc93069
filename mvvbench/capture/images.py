"""JPEG / PNG encoding, and decoding that reads the header before it allocates anything.

Images are BGR ``uint8`` ``(H, W, 3)`` arrays, as OpenCV returns them.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mvvbench.capture.errors import CaptureError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SOI = b"\xff\xd8"
MAX_IMAGE_SIDE = 16384
"""Largest width or height a capture image may declare: beyond it a header is taken as corrupt."""
_REDUCED_FLAGS = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4, 8: cv2.IMREAD_REDUCED_COLOR_8}
# JPEG start-of-frame markers carry the image size; C4 (DHT), C8 (JPG) and CC (DAC) share the range.
_JPEG_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


@dataclass(frozen=True)
class ImageHeader:
    """What an encoded image's header declares: ``format`` ("jpeg" or "png"), width and height in pixels."""

    format: str
    width: int
    height: int


class ImageHeaderError(ValueError):
    """Encoded bytes whose header is not a readable JPEG or PNG header."""


def read_header(data: bytes) -> ImageHeader:
    """Parse the size from a PNG IHDR chunk or a JPEG start-of-frame segment, without decoding.

    Raises ImageHeaderError when the bytes are neither, or the header is cut short.
    """
    if data.startswith(PNG_SIGNATURE):
        if len(data) < 24 or data[12:16] != b"IHDR":
            raise ImageHeaderError("PNG without an IHDR chunk")
        width, height = struct.unpack(">II", data[16:24])
        return ImageHeader("png", width, height)
    if data.startswith(JPEG_SOI):
        return _jpeg_header(data)
    raise ImageHeaderError(f"not a JPEG or PNG image (first bytes {data[:8]!r})")


def _jpeg_header(data: bytes) -> ImageHeader:
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            raise ImageHeaderError(f"JPEG marker expected at byte {pos}, found 0x{data[pos]:02x}")
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:  # segments without a length
            pos += 2
            continue
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        if marker in _JPEG_SOF_MARKERS:
            if pos + 9 > len(data):
                break
            height, width = struct.unpack(">HH", data[pos + 5 : pos + 9])
            return ImageHeader("jpeg", width, height)
        if marker in (0xD9, 0xDA):  # end of image or start of scan before any frame header
            break
        pos += 2 + length
    raise ImageHeaderError("JPEG without a start-of-frame header")


def encode_image(image: np.ndarray, image_format: str, *, jpeg_quality: int = 90) -> bytes:
    """BGR uint8 (H, W, 3) -> JPEG or PNG bytes."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a BGR uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    if image_format == "jpeg":
        ok, buffer = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    elif image_format == "png":
        ok, buffer = cv2.imencode(".png", image)
    else:
        raise ValueError(f"image_format must be 'jpeg' or 'png', got {image_format!r}")
    if not ok:
        raise ValueError(f"OpenCV could not encode a {image.shape} image as {image_format}")
    return buffer.tobytes()


def checked_header(
    data: bytes,
    *,
    path: str | Path,
    topic: str,
    frame: int | None,
    expected_size: tuple[int, int] | None = None,
) -> ImageHeader:
    """The header of one stored image, or a CaptureError naming where it is when it is not a sane image.

    ``expected_size`` is the calibrated (width, height); a mismatch is an error.
    """
    try:
        header = read_header(data)
    except ImageHeaderError as error:
        raise CaptureError(f"image bytes are not an image: {error}", path=path, topic=topic, frame=frame) from None
    if not (0 < header.width <= MAX_IMAGE_SIDE and 0 < header.height <= MAX_IMAGE_SIDE):
        raise CaptureError(
            f"{header.format} header declares an absurd size {header.width}x{header.height}"
            f" (at most {MAX_IMAGE_SIDE} a side); not decoding it",
            path=path,
            topic=topic,
            frame=frame,
        )
    if expected_size is not None and (header.width, header.height) != tuple(expected_size):
        raise CaptureError(
            f"image is {header.width}x{header.height} but the camera is calibrated for {expected_size[0]}x{expected_size[1]}",
            path=path,
            topic=topic,
            frame=frame,
        )
    return header


def decode_image(
    data: bytes,
    *,
    path: str | Path,
    topic: str,
    frame: int | None,
    expected_size: tuple[int, int] | None = None,
    reduction: int = 1,
) -> np.ndarray:
    """Encoded JPEG/PNG -> BGR uint8 (H / reduction, W / reduction, 3), header checked first.

    ``reduction`` in {1, 2, 4, 8} decodes at reduced resolution (OpenCV's IMREAD_REDUCED_*),
    which for JPEG is much faster than decoding at full size and resizing.
    """
    if reduction not in _REDUCED_FLAGS:
        raise ValueError(f"reduction must be one of {sorted(_REDUCED_FLAGS)}, got {reduction}")
    checked_header(data, path=path, topic=topic, frame=frame, expected_size=expected_size)
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), _REDUCED_FLAGS[reduction])
    if image is None:
        raise CaptureError("image bytes do not decode (corrupt JPEG/PNG data)", path=path, topic=topic, frame=frame)
    return image
