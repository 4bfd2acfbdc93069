"""Fig. 4 (confusion matrices) and fig. 6 (per-frame errors), drawn with matplotlib's Agg backend."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvvbench.report.artifacts import ConfusionMatrix, PerFrameErrors


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@dataclass(frozen=True)
class Panel:
    """One subplot's content: a title, and either data or the reason it is missing."""

    title: str
    data: object | None
    missing_reason: str = ""


def save(fig, path: Path, *, footer: str, dpi: int) -> Path:
    """Write ``fig`` as PNG with the report label as a footer line and in the PNG metadata."""
    fig.text(0.5, 0.005, footer, ha="center", va="bottom", fontsize=7, color="0.35")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata={"Description": footer})
    pyplot().close(fig)
    return path


def _missing(ax, reason: str) -> None:
    ax.text(0.5, 0.5, f"missing\n{reason}", ha="center", va="center", wrap=True, fontsize=11, color="0.3")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_confusion_matrices(panels: list[Panel], path: Path, *, footer: str, dpi: int) -> Path:
    """Fig. 4: row-normalised confusion matrices side by side (two per row), class names on the axes."""
    plt = pyplot()
    columns = min(2, len(panels))
    rows = math.ceil(len(panels) / columns)
    classes = max((len(p.data.class_names) for p in panels if p.data is not None), default=10)
    side = max(5.0, 0.32 * classes + 2.0)
    fig, axes = plt.subplots(rows, columns, figsize=(side * columns + 1.0, side * rows + 0.6), squeeze=False)
    image = None
    for ax, panel in zip(axes.flat, panels, strict=False):
        ax.set_title(panel.title, fontsize=12)
        matrix: ConfusionMatrix | None = panel.data
        if matrix is None:
            _missing(ax, panel.missing_reason)
            continue
        image = ax.imshow(matrix.row_normalised(), cmap="viridis", vmin=0.0, vmax=1.0)
        ticks = np.arange(len(matrix.class_names))
        ax.set_xticks(ticks, matrix.class_names, rotation=90, fontsize=7)
        ax.set_yticks(ticks, matrix.class_names, fontsize=7)
        ax.set_xlabel("predicted class")
        ax.set_ylabel("true class")
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_axis_off()
    fig.suptitle("Fig. 4: confusion matrices of the Table 1 descriptors (rows normalised)", fontsize=14)
    fig.tight_layout(rect=(0, 0.02, 0.93, 0.97))
    if image is not None:
        fig.colorbar(image, cax=fig.add_axes((0.945, 0.15, 0.015, 0.7)), label="fraction of the true class")
    return save(fig, path, footer=footer, dpi=dpi)


def plot_per_frame_errors(series: list[Panel], path: Path, *, title: str, footer: str, dpi: int) -> Path:
    """Fig. 6: per-frame position error (mm) and angle error (deg) of each method over the test sequence."""
    plt = pyplot()
    fig, (ax_pos, ax_ang) = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True)
    missing = []
    for panel in series:
        errors: PerFrameErrors | None = panel.data
        if errors is None:
            missing.append(f"{panel.title} ({panel.missing_reason})")
            continue
        order = np.argsort(errors.frame_index)
        frames = errors.frame_index[order]
        line = ax_pos.plot(frames, errors.position_error_mm[order], lw=1.2,
                           label=f"{panel.title} (mean {np.mean(errors.position_error_mm):.1f} mm)")[0]  # fmt: skip
        if np.isfinite(errors.angle_error_deg).any():
            ax_ang.plot(frames, errors.angle_error_deg[order], lw=1.2, color=line.get_color(),
                        label=f"{panel.title} (mean {np.nanmean(errors.angle_error_deg):.1f}°)")  # fmt: skip
    ax_pos.set_ylabel("position error, MPJPE (mm)")
    ax_ang.set_ylabel("angle error (°)")
    ax_ang.set_xlabel("test frame index")
    for ax in (ax_pos, ax_ang):
        ax.grid(alpha=0.3)
        if ax.get_lines():
            ax.legend(fontsize=8, loc="upper right", ncol=2)
        else:
            ax.text(0.5, 0.5, "no per-frame errors tracked", ha="center", va="center", transform=ax.transAxes)
    if missing:
        ax_ang.text(0.01, 0.97, "missing: " + "; ".join(missing), transform=ax_ang.transAxes, fontsize=8,
                    va="top", color="0.3")  # fmt: skip
    fig.suptitle(title, fontsize=13)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return save(fig, path, footer=footer, dpi=dpi)
