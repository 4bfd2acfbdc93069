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
    fig.text(0.5, 0.004, footer, ha="center", va="bottom", fontsize=7, color="0.35")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata={"Description": footer})
    pyplot().close(fig)
    return path


def constrained(fig, *, bottom: float = 0.025) -> None:
    """Constrained layout that leaves a strip at the bottom for the footer."""
    fig.set_layout_engine("constrained", rect=(0.0, bottom, 1.0, 1.0 - bottom))  # left, bottom, width, height


def _missing(ax, reason: str) -> None:
    ax.text(0.5, 0.5, f"missing\n{reason}", ha="center", va="center", wrap=True, fontsize=11, color="0.3", transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])


def _annotate(ax, fractions: np.ndarray, fontsize: float) -> None:
    """Print each non-negligible fraction in its cell, dark on light cells and light on dark ones."""
    for (i, j), value in np.ndenumerate(fractions):
        if value >= 0.005:
            colour = "black" if value > 0.6 else "white"
            ax.text(j, i, f"{value:.2f}".lstrip("0"), ha="center", va="center", fontsize=fontsize, color=colour)


def plot_confusion_matrices(panels: list[Panel], path: Path, *, columns: int, footer: str, dpi: int) -> Path:
    """Fig. 4: row-normalised confusion matrices side by side, ``columns`` per row, class names on the axes."""
    plt = pyplot()
    columns = max(1, min(columns, len(panels)))
    rows = math.ceil(len(panels) / columns)
    classes = max((len(p.data.class_names) for p in panels if p.data is not None), default=10)
    side = max(4.5, 0.34 * classes + 2.2)
    fig, axes = plt.subplots(rows, columns, figsize=(side * columns + 1.2, side * rows + 0.9), squeeze=False)
    constrained(fig)
    image = None
    for ax, panel in zip(axes.flat, panels, strict=False):
        ax.set_title(panel.title, fontsize=12)
        ax.set_box_aspect(1)
        matrix: ConfusionMatrix | None = panel.data
        if matrix is None:
            _missing(ax, panel.missing_reason)
            continue
        fractions = matrix.row_normalised()
        image = ax.imshow(fractions, cmap="viridis", vmin=0.0, vmax=1.0)
        _annotate(ax, fractions, fontsize=min(9.0, 130.0 / len(matrix.class_names)))
        ticks = np.arange(len(matrix.class_names))
        ax.set_xticks(ticks, matrix.class_names, rotation=90, fontsize=8)
        ax.set_yticks(ticks, matrix.class_names, fontsize=8)
        ax.set_xlabel("predicted class")
        ax.set_ylabel("true class")
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_axis_off()
    fig.suptitle("Fig. 4: confusion matrices of the Table 1 descriptors (each row normalised)", fontsize=14)
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.6, label="fraction of the true class")
    return save(fig, path, footer=footer, dpi=dpi)


def plot_per_frame_errors(series: list[Panel], path: Path, *, title: str, footer: str, dpi: int) -> Path:
    """Fig. 6: per-frame position error (mm) and angle error (deg) of each method over the test sequence."""
    plt = pyplot()
    fig, (ax_pos, ax_ang) = plt.subplots(2, 1, figsize=(12, 7.5), sharex=True)
    constrained(fig)
    missing = []
    for panel in series:
        errors: PerFrameErrors | None = panel.data
        if errors is None:
            missing.append(f"{panel.title} ({panel.missing_reason})")
            continue
        order = np.argsort(errors.frame_index)
        frames = errors.frame_index[order]
        line = ax_pos.plot(
            frames, errors.position_error_mm[order], lw=1.2, label=f"{panel.title} (mean {np.mean(errors.position_error_mm):.1f} mm)"
        )[0]
        if np.isfinite(errors.angle_error_deg).any():
            ax_ang.plot(
                frames,
                errors.angle_error_deg[order],
                lw=1.2,
                color=line.get_color(),
                label=f"{panel.title} (mean {np.nanmean(errors.angle_error_deg):.1f}°)",
            )
    ax_pos.set_ylabel("position error, MPJPE (mm)")
    ax_ang.set_ylabel("angle error (°)")
    ax_ang.set_xlabel("test frame index")
    for ax in (ax_pos, ax_ang):
        ax.grid(alpha=0.3)
        if ax.get_lines():
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        else:
            ax.text(0.5, 0.5, "no per-frame errors tracked", ha="center", va="center", transform=ax.transAxes)
    if missing:
        ax_ang.text(0.01, 0.97, "missing: " + "; ".join(missing), transform=ax_ang.transAxes, fontsize=8, va="top", color="0.3")
    fig.suptitle(title, fontsize=13)
    return save(fig, path, footer=footer, dpi=dpi)
