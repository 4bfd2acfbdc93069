"""Fig. 7: estimated skeletons against ground truth, projected into a camera image (OpenCV drawing)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from mvvbench.report.artifacts import Predictions
from mvvbench.report.figures import Panel, constrained, pyplot, save
from mvvbench.skeleton.joints import PARENTS

TRUE_BGR = (60, 200, 60)
ESTIMATE_BGR = (40, 40, 230)


def common_frames(predictions: list[Predictions], count: int) -> list[int]:
    """``count`` capture frame indices, evenly spread over the frames every method predicted."""
    if not predictions or count <= 0:
        return []
    shared = set(predictions[0].frame_index.tolist())
    for p in predictions[1:]:
        shared &= set(p.frame_index.tolist())
    frames = sorted(shared)
    if len(frames) <= count:
        return frames
    return [frames[i] for i in np.linspace(0, len(frames) - 1, count).round().astype(int)]


def draw_skeleton(image_bgr: np.ndarray, pixels: np.ndarray, colour: tuple[int, int, int], thickness: int) -> None:
    """Draw bones (joint to parent) and joints of one skeleton, ``pixels`` (21, 2), in place; NaN joints skipped."""
    finite = np.isfinite(pixels).all(axis=1)
    points = np.where(finite[:, None], pixels, 0.0).round().astype(int)
    for joint, parent in enumerate(PARENTS):
        if parent >= 0 and finite[joint] and finite[parent]:
            cv2.line(image_bgr, tuple(points[joint]), tuple(points[parent]), colour, thickness, cv2.LINE_AA)
    for joint in np.flatnonzero(finite):
        cv2.circle(image_bgr, tuple(points[joint]), thickness + 1, colour, -1, cv2.LINE_AA)


def crop_box(pixels: np.ndarray, width: int, height: int, margin: float) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) around the finite ``pixels`` (N, 2), padded by ``margin`` x the box size, inside the image."""
    finite = pixels[np.isfinite(pixels).all(axis=1)]
    if len(finite) == 0:
        return 0, 0, width, height
    low, high = finite.min(axis=0), finite.max(axis=0)
    pad = margin * max(high - low) + 2.0
    x0, y0 = np.floor(low - pad).astype(int)
    x1, y1 = np.ceil(high + pad).astype(int)
    x0, y0 = min(max(0, x0), width - 1), min(max(0, y0), height - 1)
    return int(x0), int(y0), int(min(width, max(x1, x0 + 1))), int(min(height, max(y1, y0 + 1)))


def overlay_frame(
    image_bgr: np.ndarray, camera, predictions: list[Predictions | None], frame: int, *, margin: float, panel_height_px: int, thickness: int
) -> list[np.ndarray | None]:
    """Per method: truth and estimate over the camera image, RGB uint8, every method cropped alike.

    The crop is resampled to ``panel_height_px`` rows before drawing, so bones stay thin
    whatever the camera's resolution.
    """
    projected: list[tuple[np.ndarray, np.ndarray] | None] = []
    for p in predictions:
        if p is None:
            projected.append(None)
            continue
        row = int(np.flatnonzero(p.frame_index == frame)[0])
        projected.append((camera.project(p.positions_true[row]), camera.project(p.positions_est[row])))
    everything = np.concatenate([np.concatenate(pair) for pair in projected if pair is not None])
    x0, y0, x1, y1 = crop_box(everything, image_bgr.shape[1], image_bgr.shape[0], margin)
    scale = panel_height_px / (y1 - y0)
    crop = cv2.resize(image_bgr[y0:y1, x0:x1], (max(1, round((x1 - x0) * scale)), panel_height_px), interpolation=cv2.INTER_LINEAR)
    panels = []
    for pair in projected:
        if pair is None:
            panels.append(None)
            continue
        canvas = crop.copy()
        true_px, est_px = ((pixels - (x0, y0)) * scale for pixels in pair)
        draw_skeleton(canvas, true_px, TRUE_BGR, thickness + 2)
        draw_skeleton(canvas, est_px, ESTIMATE_BGR, thickness)
        panels.append(cv2.cvtColor(canvas, cv2.COLOR_BGR2RGB))
    return panels


def plot_skeleton_grid(
    capture,
    methods: list[Panel],
    frames: list[int],
    path: Path,
    *,
    camera_index: int,
    margin: float,
    panel_height_px: int,
    thickness_px: int,
    footer: str,
    dpi: int,
    subtitle: str = "",
) -> Path:
    """Fig. 7: a grid of frames (rows) x methods (columns); green truth, red estimate, camera ``camera_index``;
    ``subtitle`` follows the title (the configuration and fold shown)."""
    if not 0 <= camera_index < len(capture.cameras):
        raise ValueError(f"fig. 7 camera index {camera_index} is outside the capture's {len(capture.cameras)} cameras")
    camera = capture.cameras[camera_index]
    plt = pyplot()
    fig, axes = plt.subplots(len(frames), len(methods), figsize=(2.6 * len(methods) + 0.4, 3.4 * len(frames) + 0.8), squeeze=False)
    constrained(fig)
    for r, frame in enumerate(frames):
        image = capture.frame(frame).images[camera_index]
        images = overlay_frame(
            image, camera, [m.data for m in methods], frame, margin=margin, panel_height_px=panel_height_px, thickness=thickness_px
        )
        for c, (method, rgb) in enumerate(zip(methods, images, strict=True)):
            ax = axes[r, c]
            ax.set_xticks([])
            ax.set_yticks([])
            if rgb is None:
                ax.text(
                    0.5, 0.5, f"missing\n{method.missing_reason}", ha="center", va="center", fontsize=9, transform=ax.transAxes, wrap=True
                )
            else:
                ax.imshow(rgb)
            if r == 0:
                ax.set_title(method.title, fontsize=12)
            if c == 0:
                ax.set_ylabel(f"frame {frame}", fontsize=11)
    handles = [
        plt.Line2D([], [], color=np.array(TRUE_BGR[::-1]) / 255, lw=3, label="ground truth"),
        plt.Line2D([], [], color=np.array(ESTIMATE_BGR[::-1]) / 255, lw=3, label="estimate"),
    ]
    fig.legend(handles=handles, loc="outside upper right", fontsize=10, ncol=2)
    fig.suptitle(f"Fig. 7: estimated skeletons over camera {camera.name}" + (f" ({subtitle})" if subtitle else ""), fontsize=13)
    return save(fig, path, footer=footer, dpi=dpi)
