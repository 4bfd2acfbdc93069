"""Views whose frames are not the calibrated size: refuse, or fit them by an explicit choice.

The motivating case is codec padding: H.264 codes 16-row macroblocks, so a calibration made on
1088-row frames meets 1080-row videos (or the other way round). ``conf/import.yaml`` picks one
of (``size_mismatch=...``):

- ``refuse`` (default): the import stops, naming the view, both sizes and this option.
- ``scale``: the video was resized after calibration (a proxy, a downscaled export). The frames
  stay as they are and the camera's intrinsics follow them: with pixel centres at integers
  (docs/conventions.md), a resize by ``s`` maps ``x -> s (x + 0.5) - 0.5``, so
  ``K' = [[sx, 0, (sx - 1) / 2], [0, sy, (sy - 1) / 2], [0, 0, 1]] @ K``, ``sx = W_video / W_cal``,
  ``sy = H_video / H_cal``. Lens distortion acts on normalised coordinates and is unchanged.
- ``crop`` / ``pad``: the calibrated image and the video share pixels, one holds rows or columns
  the other lacks. The frames are cut (``crop``, frame larger) or filled (``pad``, frame smaller)
  to the calibrated size; ``K`` is unchanged. ``size_anchor`` says where the calibrated image sits
  in the frame: ``top_left`` (codec padding is at the bottom and right) or ``centre``.
  ``size_pad`` fills with ``replicate`` (the edge row or column: the matte there repeats the
  nearest real pixels, so a padded band neither adds nor carves much) or ``black`` (no evidence:
  eq. 1 gives 0, so voxels seen only through the band are carved away in that view).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from mvvbench.capture.camera import Camera
from mvvbench.capture.errors import CaptureError

SIZE_MISMATCH_MODES = ("refuse", "scale", "crop", "pad")
SIZE_ANCHORS = ("top_left", "centre")
PAD_FILLS = ("replicate", "black")


@dataclass(frozen=True)
class SizeFit:
    """How a frame whose size differs from its camera's gets in; fields as ``size_*`` in ``conf/import.yaml``
    (``size_mismatch``, ``size_anchor``, ``size_pad``), which holds their defaults."""

    mode: str
    anchor: str
    pad: str

    def __post_init__(self) -> None:
        for value, allowed, key in (
            (self.mode, SIZE_MISMATCH_MODES, "size_mismatch"),
            (self.anchor, SIZE_ANCHORS, "size_anchor"),
            (self.pad, PAD_FILLS, "size_pad"),
        ):
            if value not in allowed:
                raise ValueError(f"{key} must be one of {'|'.join(allowed)}, got {value!r}")


def mismatch_message(frame_size: tuple[int, int], width: int, height: int, camera_name: str) -> str:
    """The refusal: both sizes (pixels), and the option that lets such a view in."""
    (w, h), (cw, ch) = frame_size, (width, height)
    hint = "pad" if w <= cw and h <= ch else "crop" if w >= cw and h >= ch else "crop|pad"
    return (
        f"frames are {w}x{h} but the calibration of {camera_name} says {cw}x{ch}; set size_mismatch={hint} "
        f"(frames cut or filled to the calibrated size, K unchanged; size_anchor=top_left|centre) "
        f"or size_mismatch=scale (the intrinsics scaled to the video)"
    )


def scaled_camera(camera: Camera, width: int, height: int) -> Camera:
    """``camera`` with its intrinsics resized to ``width`` x ``height`` pixels (module docstring)."""
    if width <= 0 or height <= 0:
        raise ValueError(f"frame size must be positive, got {width}x{height}")
    sx, sy = width / camera.width, height / camera.height
    resize = np.array([[sx, 0.0, (sx - 1.0) / 2.0], [0.0, sy, (sy - 1.0) / 2.0], [0.0, 0.0, 1.0]])
    return replace(camera, K=resize @ camera.K, width=int(width), height=int(height))


def camera_for_view(camera: Camera, frame_size: tuple[int, int], fit: SizeFit, *, path: Path) -> Camera:
    """The camera to store for a view whose frames are ``frame_size`` = (width, height) pixels.

    Raises ``CaptureError`` naming ``path`` when the sizes differ and ``fit`` does not allow it.
    """
    if tuple(frame_size) == (camera.width, camera.height):
        return camera
    w, h = frame_size
    if fit.mode == "scale":
        return scaled_camera(camera, w, h)
    larger, smaller = (w > camera.width or h > camera.height), (w < camera.width or h < camera.height)
    if fit.mode == "refuse" or (fit.mode == "crop" and smaller) or (fit.mode == "pad" and larger):
        prefix = "" if fit.mode == "refuse" else f"size_mismatch={fit.mode} cannot fit them: "
        raise CaptureError(prefix + mismatch_message((w, h), camera.width, camera.height, camera.name), path=path)
    return camera


def fit_image(image: np.ndarray, width: int, height: int, fit: SizeFit) -> np.ndarray:
    """A (H, W, 3) BGR frame cut (``crop``) or filled (``pad``) to (height, width, 3), same dtype.

    ``fit.anchor`` places the calibrated image in the frame; an image already of that size is
    returned as it is.
    """
    h, w = image.shape[:2]
    if (w, h) == (width, height):
        return image
    if fit.mode == "crop":
        if w < width or h < height:
            raise ValueError(f"cannot crop a {w}x{h} frame to {width}x{height}")
        top, left = ((h - height) // 2, (w - width) // 2) if fit.anchor == "centre" else (0, 0)
        return np.ascontiguousarray(image[top : top + height, left : left + width])
    if fit.mode == "pad":
        if w > width or h > height:
            raise ValueError(f"cannot pad a {w}x{h} frame to {width}x{height}")
        top, left = ((height - h) // 2, (width - w) // 2) if fit.anchor == "centre" else (0, 0)
        border = cv2.BORDER_REPLICATE if fit.pad == "replicate" else cv2.BORDER_CONSTANT
        return cv2.copyMakeBorder(image, top, height - h - top, left, width - w - left, border, value=(0, 0, 0))
    raise ValueError(f"fit_image crops or pads; size_mismatch={fit.mode} does not change the frames")
