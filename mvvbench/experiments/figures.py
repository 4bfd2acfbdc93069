"""The pictures a cell logs: its confusion matrix (Table 1) and per-frame errors (Table 2)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def confusion_matrix_png(matrix: np.ndarray, names: Sequence[str], path: Path, *, title: str) -> Path:
    """Row-normalised confusion matrix (rows true class, columns predicted), counts annotated."""
    plt = _pyplot()
    counts = np.asarray(matrix, dtype=np.int64)
    rates = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    size = max(6.0, 0.38 * len(names))
    figure, axes = plt.subplots(figsize=(size, size), layout="constrained")
    image = axes.imshow(rates, vmin=0.0, vmax=1.0, cmap="viridis")
    axes.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
    axes.set_yticks(range(len(names)), names, fontsize=7)
    axes.set_xlabel("predicted pose")
    axes.set_ylabel("true pose")
    axes.set_title(title)
    for (row, column), count in np.ndenumerate(counts):
        if count:
            axes.text(column, row, str(count), ha="center", va="center", fontsize=6, color="black" if rates[row, column] > 0.5 else "white")
    figure.colorbar(image, ax=axes, shrink=0.7, label="fraction of the true class")
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def per_frame_errors_png(frame_index: np.ndarray, position_mm: np.ndarray, angle_deg: np.ndarray | None, path: Path, *, title: str) -> Path:
    """Per-frame MPJPE (mm) and, where the method has one, mean joint angle error (deg)."""
    plt = _pyplot()
    rows = 1 if angle_deg is None else 2
    figure, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), sharex=True, layout="constrained", squeeze=False)
    axes[0, 0].plot(frame_index, position_mm, lw=1.2)
    axes[0, 0].set_ylabel("position error (mm)")
    axes[0, 0].set_title(title)
    if angle_deg is not None:
        axes[1, 0].plot(frame_index, angle_deg, lw=1.2, color="tab:orange")
        axes[1, 0].set_ylabel("angle error (deg)")
    axes[-1, 0].set_xlabel("test frame")
    for axis in axes[:, 0]:
        axis.grid(alpha=0.3)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
