"""Per-camera frame sources: a video file or a folder of images (anything OpenCV reads)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mvvbench.capture.camera import Camera
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.images import ImageHeaderError, read_header
from mvvbench.capture.importers.frame_size import SizeFit, fit_image, mismatch_message

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm", ".jp2")


def _natural_key(path: Path) -> list[object]:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", path.name)]


@dataclass
class ViewSource:
    """One camera's frames: ``frame_count``, ``frame_rate`` (Hz, None for an image folder),
    ``frame_size`` ((width, height) pixels of the first frame) and ``frames(start, count, size)``
    yielding JPEG/PNG bytes (an image file of the calibrated size is passed through unchanged)
    or BGR uint8 (H, W, 3) arrays."""

    path: Path
    frame_count: int
    frame_rate: float | None
    frame_size: tuple[int, int]
    files: list[Path] | None = None

    @classmethod
    def open(cls, path: str | Path) -> ViewSource:
        path = Path(path)
        if path.is_dir():
            files = sorted((p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
            if not files:
                raise CaptureError(f"no image files ({', '.join(IMAGE_SUFFIXES)}) in this folder", path=path)
            return cls(path, len(files), None, _image_file_size(files[0]), files)
        if not path.is_file():
            raise CaptureError("view source does not exist (expected a video file or an image folder)", path=path)
        video = cv2.VideoCapture(str(path))
        if not video.isOpened():
            raise CaptureError("OpenCV cannot open this video", path=path)
        try:
            count = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
            fps = float(video.get(cv2.CAP_PROP_FPS)) or None
            size = (int(video.get(cv2.CAP_PROP_FRAME_WIDTH)), int(video.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            if min(size) <= 0:  # a container that does not declare it: the first frame does
                ok, first = video.read()
                if not ok:
                    raise CaptureError("OpenCV cannot read the first frame of this video", path=path)
                size = (first.shape[1], first.shape[0])
        finally:
            video.release()
        return cls(path, count, fps, size)

    def frames(self, start: int, count: int, camera: Camera, fit: SizeFit) -> Iterator[bytes | np.ndarray]:
        """``count`` frames from frame ``start`` at the camera's size (``camera.width`` x ``camera.height`` pixels).

        A frame of another size is cut or filled to it when ``fit`` says ``crop`` or ``pad``
        (``frame_size.py``); otherwise it raises ``CaptureError`` naming the option.
        """
        size = (camera.width, camera.height)
        if self.files is not None:
            for k, file in enumerate(self.files[start : start + count], start=start):
                yield self._image_file(file, k, size, fit, camera.name)
            return
        video = cv2.VideoCapture(str(self.path))
        try:
            if start:
                video.set(cv2.CAP_PROP_POS_FRAMES, start)
            for k in range(start, start + count):
                ok, image = video.read()
                if not ok:
                    raise CaptureError(f"video ends before frame {k}", path=self.path, frame=k)
                yield self._checked(image, k, size, fit, camera.name)
        finally:
            video.release()

    def _image_file(self, file: Path, k: int, size: tuple[int, int], fit: SizeFit, name: str) -> bytes | np.ndarray:
        data = file.read_bytes()
        try:
            header = read_header(data)
        except ImageHeaderError:
            header = None
        if header is not None and (header.width, header.height) == tuple(size):
            return data
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise CaptureError("OpenCV cannot read this image", path=file, frame=k)
        return self._checked(image, k, size, fit, name, where=file)

    def _checked(self, image: np.ndarray, k: int, size: tuple[int, int], fit: SizeFit, name: str, where: Path | None = None) -> np.ndarray:
        width, height = size
        frame_size = (image.shape[1], image.shape[0])
        if frame_size == (width, height):
            return image
        fits = (fit.mode == "crop" and frame_size[0] >= width and frame_size[1] >= height) or (
            fit.mode == "pad" and frame_size[0] <= width and frame_size[1] <= height
        )
        if not fits:
            raise CaptureError(mismatch_message(frame_size, width, height, name), path=where or self.path, frame=k)
        return fit_image(image, width, height, fit)


def _image_file_size(file: Path) -> tuple[int, int]:
    """(width, height) of an image file: from its JPEG/PNG header, else by decoding it."""
    data = file.read_bytes()
    try:
        header = read_header(data)
        return header.width, header.height
    except ImageHeaderError:
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise CaptureError("OpenCV cannot read this image", path=file)
    return image.shape[1], image.shape[0]
