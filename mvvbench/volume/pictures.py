"""Pictures of one frame's volume stage, as PNG (matplotlib, Agg).

- ``pvh_frame<i>.png``: the PVH's voxels above D, coloured by occupancy (like the paper's fig. 3).
- ``shells_frame<i>.png``: the five shells of the spatial histogram with the fixed D (top row)
  and with the dynamic D (bottom row), latitude up, longitude across (like figs. 2 and 5);
  with ``kind: dft`` a third row shows the DFT magnitudes.
- ``occupancy_frame<i>.png``: the occupancy histogram (counts per tau step, smoothed) with
  the dynamic D marked: where eqs. 8-9 put the threshold.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mvvbench.volume.config import RepresentationConfig
from mvvbench.volume.histogram import dft_histogram


def write_volume_pictures(
    capture_path: str | os.PathLike[str],
    frame_index: int,
    representation_cfg: RepresentationConfig | Mapping[str, Any],
    out_dir: str | os.PathLike[str],
) -> list[Path]:
    """Render frame ``frame_index`` of a capture; returns the PNG paths written to ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mvvbench.capture.reader import open_capture
    from mvvbench.volume.features import capture_front_end, representation_config

    config = representation_config(representation_cfg)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open_capture(capture_path) as capture:
        if not 0 <= frame_index < capture.frame_count:
            raise ValueError(f"{capture_path}: frame {frame_index} is outside [0, {capture.frame_count})")
        front = capture_front_end(capture, config)
        mattes = front.mattes_from_images(front.decode(capture.encoded_images(frame_index)))
        hull = front.hull(mattes)
    centroid = _centroid(hull)
    dynamic = front.threshold(hull, dynamic=True)
    fixed_d = config.fixed_threshold
    before = front.spatial_histogram(hull, centroid, fixed_d)
    after = front.spatial_histogram(hull, centroid, dynamic.value)
    paths = [
        _pvh_picture(plt, hull, dynamic.value, centroid, out / f"pvh_frame{frame_index}.png", frame_index),
        _shell_picture(plt, before, after, fixed_d, dynamic.value, config, out / f"shells_frame{frame_index}.png", frame_index),
        _occupancy_picture(plt, dynamic, out / f"occupancy_frame{frame_index}.png", frame_index),
    ]
    return paths


def _centroid(hull) -> np.ndarray:
    from mvvbench.volume.hull import weighted_centroid

    return weighted_centroid(hull.positions, hull.occupancy)


def _pvh_picture(plt, hull, threshold: float, centroid: np.ndarray, path: Path, frame: int) -> Path:
    keep = hull.occupancy > threshold
    points, occupancy = hull.positions[keep], hull.occupancy[keep]
    figure = plt.figure(figsize=(6, 7))
    axes = figure.add_subplot(projection="3d")
    scatter = axes.scatter(
        points[:, 0],
        points[:, 1],
        points[:, 2],
        c=occupancy,
        cmap="viridis",
        s=6,
        marker="s",
        vmin=threshold,
        vmax=max(float(occupancy.max(initial=threshold)), threshold + 1e-6),
    )
    if np.all(np.isfinite(centroid)):
        axes.scatter(*centroid, color="red", s=40, label="centroid")
        axes.legend(loc="upper left")
    if len(points):
        middle = 0.5 * (points.min(axis=0) + points.max(axis=0))
        half = 0.5 * float((points.max(axis=0) - points.min(axis=0)).max()) + 0.05
        axes.set_xlim(middle[0] - half, middle[0] + half)
        axes.set_ylim(middle[1] - half, middle[1] + half)
        axes.set_zlim(middle[2] - half, middle[2] + half)
    axes.set_box_aspect((1, 1, 1))
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_zlabel("z (m)")
    axes.set_title(f"PVH, frame {frame}: {keep.sum()} voxels with p > D = {threshold:.3g}")
    figure.colorbar(scatter, ax=axes, shrink=0.6, label="occupancy p(V)")
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return path


def _shell_picture(plt, before, after, fixed_d, dynamic_d, config: RepresentationConfig, path: Path, frame: int) -> Path:
    rows = [(before, f"fixed D = {fixed_d:.3g}"), (after, f"dynamic D = {dynamic_d:.3g}")]
    if config.kind == "dft":
        rows.append((dft_histogram(after), "|DFT| along longitude (dynamic D)"))
    shells = before.shape[0]
    figure, axes = plt.subplots(len(rows), shells, figsize=(2.6 * shells, 2.6 * len(rows)), squeeze=False)
    for r, (histogram, title) in enumerate(rows):
        for s in range(shells):
            image = axes[r, s].imshow(histogram[s], origin="lower", cmap="magma", aspect="auto")
            axes[r, s].set_title(f"shell {s}" if r == 0 else "", fontsize=9)
            axes[r, s].set_xticks([])
            axes[r, s].set_yticks([])
            figure.colorbar(image, ax=axes[r, s], fraction=0.046)
        axes[r, 0].set_ylabel(f"{title}\nlatitude (S to N)", fontsize=8)
    for s in range(shells):
        axes[-1, s].set_xlabel("longitude 0 to 2 pi" if config.kind == "spatial" or len(rows) < 3 else "frequency", fontsize=8)
    figure.suptitle(f"Spherical histogram, frame {frame} (k = {config.steepness:g}, R_max = {config.r_max_m:g} m)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def _occupancy_picture(plt, threshold, path: Path, frame: int) -> Path:
    levels = threshold.levels
    counts = -np.diff(threshold.survivors).astype(float)
    figure, axes = plt.subplots(figsize=(7, 3.5))
    axes.step(levels[1:-1], counts[1:], where="post", color="0.6", label="voxels per tau step")
    axes.plot(levels[1:-1], threshold.smoothed[1:], color="C0", label="smoothed")
    axes.axvline(threshold.value, color="C3", label=f"D = {threshold.value:.3g}")
    geometric = levels[2] - levels[1] < 0.5 * (levels[-1] - levels[-2])
    axes.set_xscale("log" if geometric else "linear")
    axes.set_yscale("symlog", linthresh=1)
    axes.set_ylim(bottom=0)
    axes.set_xlabel("occupancy tau")
    axes.set_ylabel("count")
    axes.set_title(f"Occupancy histogram, frame {frame}")
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
