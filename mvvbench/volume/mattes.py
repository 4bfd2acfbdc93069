"""Soft foreground mattes, float32 (H, W) in [0, 1] (1 = performer), and image decoding.

- Blue dominance (eq. 1): ``B(I) = 1 - B / (R + G + B) = (R + G) / (R + G + B)``. A black pixel
  (R + G + B = 0) carries no evidence and gets 0: an unlit region is not called foreground.
- Key clip levels, as any chroma keyer has: eq. 1 alone scores a lit blue screen 0.3-0.5 (its
  red and green are not zero), and the product over C views of such values leaves ~0.4^C in
  every empty voxel; summed over ~10^5 empty voxels that outweighs the performer and drags
  the centroid to the middle of the volume. ``key_levels`` maps ``[black, black + softness]``
  linearly onto [0, 1] (clipped), with ``black`` the screen's level in this view: a fixed
  value, or ``auto``, the mode of the view's matte (the screen fills most of a view) plus a
  margin. Pixels darker than ``dark`` (R + G + B, 8-bit units) get 0 first: eq. 1 is a
  ratio, and on an unlit region (the grid above the screen) it is sensor noise.
  ``key: null`` in the config keeps the literal eq. 1.
- Background subtraction, for footage without a blue screen: a per-camera background image
  (the per-pixel median over sampled frames, or OpenCV's MOG2 trained on them and read back
  with ``getBackgroundImage``), and ``matte = 1 - exp(-(d / scale)^2)`` with ``d`` the
  Euclidean BGR distance to the background, in 8-bit intensity units.

Images are BGR uint8 (H, W, 3) as OpenCV returns them. JPEGs can be decoded at 1/2, 1/4 or
1/8 resolution directly by the DCT (``cv2.IMREAD_REDUCED_COLOR_*``); other formats are decoded
in full and shrunk with ``cv2.INTER_AREA`` to the same size.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d

from mvvbench.volume.projection import reduced_size

MATTE_SOURCES = ("blue_dominance", "background")
BACKGROUND_MODELS = ("median", "mog2")
_DECODE_FLAGS = {
    1: cv2.IMREAD_COLOR,
    2: cv2.IMREAD_REDUCED_COLOR_2,
    4: cv2.IMREAD_REDUCED_COLOR_4,
    8: cv2.IMREAD_REDUCED_COLOR_8,
}
# Row vectors for cv2.transform; the last column adds a constant, so 0 / 0 becomes 0 / 1e-6.
_SUM_BGR = np.array([[1.0, 1.0, 1.0, 1e-6]], np.float32)
_SUM_GR = np.array([[0.0, 1.0, 1.0]], np.float32)


def decode_image(data: bytes, *, reduction: int = 1, width: int | None = None, height: int | None = None) -> np.ndarray:
    """Encoded image bytes -> (ceil(H / r), ceil(W / r), 3) uint8 BGR at ``1 / reduction``.

    ``width`` and ``height`` (full resolution, pixels) are checked when given.
    """
    if reduction not in _DECODE_FLAGS:
        raise ValueError(f"reduction must be one of {sorted(_DECODE_FLAGS)}, got {reduction}")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), _DECODE_FLAGS[reduction])
    if image is None:
        raise ValueError(f"could not decode a {len(data)}-byte image")
    if width is not None and height is not None:
        want_w, want_h = reduced_size(width, height, reduction)
        if image.shape[:2] != (want_h, want_w):
            full = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if reduction > 1 else image
            if full.shape[:2] != (height, width):
                raise ValueError(f"image is {full.shape[1]}x{full.shape[0]}, the camera says {width}x{height}")
            image = cv2.resize(full, (want_w, want_h), interpolation=cv2.INTER_AREA)
    return image


def blue_dominance(image: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
    """Eq. 1 on a (H, W, 3) uint8 BGR image -> (H, W) float32 in [0, 1] (into ``out`` if given)."""
    return _blue_dominance(image, out)[0]


def _blue_dominance(image: np.ndarray, out: np.ndarray | None, *, dark: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1 and the (H, W) float32 ``R + G + B + 1e-6`` it divides by (integer sums are exact in float32).

    ``dark`` > 0: pixels whose sum is below it get matte 0 (their divisor is made infinite, and a
    finite sum over infinity is exactly 0); their returned divisor is infinite too.
    """
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a (H, W, 3) BGR image, got shape {image.shape}")
    bgr = image.astype(np.float32)
    total = cv2.transform(bgr, _SUM_BGR)
    not_blue = cv2.transform(bgr, _SUM_GR)
    if dark > 0:
        # threshold keeps src > thresh: the float32 just below dark keeps exactly the sums >= dark.
        below_dark = float(np.nextafter(np.float32(dark), np.float32(-np.inf)))
        unlit = cv2.threshold(total, below_dark, np.inf, cv2.THRESH_BINARY_INV)[1]
        cv2.add(total, unlit, dst=total)
    if out is None:
        return cv2.divide(not_blue, total), total
    cv2.divide(not_blue, total, dst=out)
    return out, total


def keyed_blue_dominance(
    image: np.ndarray, *, out: np.ndarray | None = None, dark: float, black: float | str, softness: float, margin: float
) -> np.ndarray:
    """The chroma key of one view: eq. 1, the dark gate, then the clip levels (module docstring).

    The same matte as ``key_levels(gate_dark(blue_dominance(image), image, dark=dark), ...)``,
    with the gate read off eq. 1's own sum rather than a second pass over the image.

    Args:
        image: (H, W, 3) uint8 BGR.
        out: (H, W) float32 to write the matte into (allocated when None).
        dark: R + G + B below this (8-bit units, in [0, 255)) is unlit: matte 0; 0 disables the gate.
        black: the screen's level, in [0, 1), or ``"auto"`` (:func:`screen_level` + ``margin``).
        softness: the key's ramp width above ``black``.
        margin: added to the screen's level when ``black`` is ``"auto"``.
    Returns:
        (H, W) float32 matte in [0, 1] (``out`` when given).
    """
    if dark and not 0 < dark < 255:
        raise ValueError(f"key dark level must lie in (0, 255), got {dark}")
    # R + G + B is an integer, so R + G + B + 1e-6 < dark exactly when R + G + B < dark
    # (for any dark not within 1e-6 above an integer).
    matte, _ = _blue_dominance(image, out, dark=dark)
    level = screen_level(matte, margin=margin) if black == "auto" else float(black)
    return key_levels(matte, black=level, softness=softness)


def screen_level(matte: np.ndarray, *, margin: float, bins: int = 200, smooth_bins: float = 3.0, stride: int = 3) -> float:
    """The blue screen's level in one view: the mode of the (H, W) eq. 1 matte's smoothed
    histogram (every ``stride``-th pixel; unlit pixels, gated to exactly 0, left out) + ``margin``.

    The screen fills most of a view, so its eq. 1 value is the density's peak whatever else the
    view holds (a quantile would move with how much of it the unlit grid or a performer takes).
    The smoothing (``smooth_bins`` histogram bins) keeps a grey region, which eq. 1 scores at
    exactly 2/3, from outweighing the screen's wider spread of values.
    """
    sample = np.ascontiguousarray(matte[::stride, ::stride]).reshape(-1)
    sample = sample[sample > 0]
    if sample.size == 0:
        return margin
    counts, edges = _unit_histogram(sample, bins)
    density = gaussian_filter1d(counts.astype(np.float64), smooth_bins, mode="constant")
    peak = int(np.argmax(density))
    return float(0.5 * (edges[peak] + edges[peak + 1])) + margin


def _unit_histogram(sample: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.histogram(sample, bins, range=(0, 1))`` of a float32 sample in [0, 1], bin for bin and
    edge for edge, without its general-purpose passes (range mask, sorting fallbacks)."""
    edges = np.linspace(0.0, 1.0, bins + 1, dtype=np.float32)
    scaled = sample * np.float32(bins)
    index = scaled.astype(np.intp)
    # The edges decide, as np.histogram's do; only a value within rounding of an edge can differ.
    fraction = scaled - index
    near = np.flatnonzero((fraction < 1e-3) | (fraction > 1 - 1e-3))
    if near.size:
        value, at = sample[near], np.minimum(index[near], bins - 1)
        at -= value < edges[at]
        at += (value >= edges[at + 1]) & (at != bins - 1)
        index[near] = at
    return np.bincount(index, minlength=bins), edges


def gate_dark(matte: np.ndarray, image: np.ndarray, *, dark: float) -> np.ndarray:
    """In place: zero the (H, W) ``matte`` where the (H, W, 3) uint8 BGR ``image`` sums below ``dark``."""
    if dark > 0:
        # On uint8 the sum saturates at 255, which leaves the comparison with dark < 255 exact.
        if not 0 < dark < 255:
            raise ValueError(f"key dark level must lie in (0, 255), got {dark}")
        total = cv2.transform(image, _SUM_BGR[:, :3])
        matte[total < dark] = 0.0
    return matte


def key_levels(matte: np.ndarray, *, black: float, softness: float) -> np.ndarray:
    """In place: (H, W) float32 matte -> ``clip((m - black) / softness, 0, 1)``; returns ``matte``."""
    if softness <= 0:
        raise ValueError(f"key softness must be positive, got {softness}")
    cv2.subtract(matte, float(black), dst=matte)
    cv2.multiply(matte, 1.0 / softness, dst=matte)
    np.clip(matte, 0.0, 1.0, out=matte)
    return matte


def difference_matte(image: np.ndarray, background: np.ndarray, *, scale: float, out: np.ndarray | None = None) -> np.ndarray:
    """``1 - exp(-(|I - B| / scale)^2)`` per pixel: (H, W, 3) uint8 image and background -> (H, W) float32."""
    if image.shape != background.shape:
        raise ValueError(f"image {image.shape} and background {background.shape} differ in shape")
    diff = cv2.absdiff(image, background).astype(np.float32)
    squared = cv2.transform(diff * diff, np.array([[1.0, 1.0, 1.0]], np.float32) * np.float32(-1.0 / scale**2))
    result = cv2.exp(squared)
    if out is None:
        return 1.0 - result
    np.subtract(1.0, result, out=out)
    return out


def fit_background(images: Sequence[np.ndarray], *, model: str = "median") -> np.ndarray:
    """Background image of one camera from (T,) frames, each (H, W, 3) uint8 BGR -> (H, W, 3) uint8."""
    if not len(images):
        raise ValueError("a background model needs at least one frame")
    if model == "median":
        return np.median(np.stack(images), axis=0).astype(np.uint8)
    if model == "mog2":
        subtractor = cv2.createBackgroundSubtractorMOG2(history=len(images), detectShadows=False)
        for image in images:
            subtractor.apply(image)
        return subtractor.getBackgroundImage()
    raise ValueError(f"background model must be one of {BACKGROUND_MODELS}, got {model!r}")
