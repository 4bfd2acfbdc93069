"""The robustness study in the report: Table 1's rows and the information ladder across capture settings.

The cells are the tracked runs of the table ``robustness`` (``conf/experiment/robustness.yaml``,
``mvvbench.experiments.robustness``), selected as Table 1's are (``store.select_cells``) and grouped
over folds (``folds.fold_cells``); their keys carry the capture ``setting``, and a setting's facing
spread and twins are read back from its runs' params. Writes ``robustness.md`` (MAP and pair-merged
accuracy, rows x settings, mean ± 95% interval over folds and n; paired differences between rows),
``robustness.csv`` (one record per row and setting) and ``robustness.png`` (MAP against facing
spread, one line per row: natural twins solid, exact twins dashed), and the index's section.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvvbench.report import formats
from mvvbench.report.figures import constrained, pyplot, save
from mvvbench.report.folds import Estimate, FoldedRun
from mvvbench.report.label import ReportLabel
from mvvbench.report.store import CellKey
from mvvbench.report.tables import MISSING, TABLE1_ROWS, Column, Marker, Table, Value, provenance, table1_row_label, with_interval

TABLE = "robustness"
FILES = ("robustness.md", "robustness.csv")
FIGURE = "robustness.png"
# Table 1's rows, then the information ladder's own rungs: the order of the rows and the figure's lines.
ROWS: tuple[str, ...] = (*TABLE1_ROWS, "JOINTS+SVM", "SPATIAL+SVM")
METRICS: dict[str, str] = {"map_pct": "MAP %", "pair_merged_accuracy_pct": "pair-merged accuracy %"}
# Paired differences of MAP (same folds, same held-out performers): (minuend, subtrahend, what it isolates).
DIFFERENCES: tuple[tuple[str, str, str], ...] = (
    ("DFT+SVM", "SPATIAL+SVM", "the DFT's invariance to facing, for the same SVM"),
    ("CNN1+DA2+SVM", "DFT+SVM", "CNN1's descriptor over the DFT (the paper: +12.37)"),
)
READING = (
    "How to read it. Each column is one synthetic ROM capture, made with a facing spread (each frame's yaw uniform "
    "within ± that many degrees of the front: 0, everyone faces the front; 180, every way) and twins (`natural`: "
    "left/right variants as performers make them; `exact`: exact mirror images); Table 1's own capture is 30°, "
    "natural. SPATIAL+SVM and DFT+SVM are the same SVM without and with |DFT| along longitude, so their gap (the "
    "differences table) is what the DFT's invariance to facing is worth: nothing to undo where everyone faces the "
    "front, and the DFT earns its keep where that gap grows with the spread. The DFT magnitude is also blind to "
    "mirror images, so with exact twins DFT+SVM's MAP drops while its pair-merged accuracy stays high, whatever the "
    "facing: a DFT row far from the paper's 75.62 that moves with the twins, not the spread, is the twins' doing. "
    "DA1's random longitude roll is what should keep the CNN1 rows level as the spread widens, where SPATIAL+SVM, "
    "trained without it, falls; at 180 the data already faces every way and the roll adds nothing it does not "
    "already see. JOINTS+SVM, on the ground-truth joints, is the ceiling of every column. Where a row departs from "
    "the paper, the column that brings it closest to the paper's figure names the studio choice that would explain it."
)


@dataclass(frozen=True)
class Setting:
    """A capture setting as its runs record it: ``name``, ``facing_spread_deg`` (degrees), ``twins``."""

    name: str
    facing_spread_deg: float
    twins: str

    @property
    def label(self) -> str:
        return f"{self.facing_spread_deg:g}°, {self.twins}"


def settings_of(cells: Mapping[CellKey, FoldedRun]) -> list[Setting]:
    """The settings the cells cover: natural twins first, then by facing spread, then by name."""
    found = {
        key.setting: Setting(key.setting, float(cell.params.get("facing_spread_deg", "nan")), cell.params.get("twins", ""))
        for key, cell in cells.items()
    }
    return sorted(found.values(), key=lambda s: (s.twins != "natural", s.facing_spread_deg, s.name))


def row_keys(cells: Mapping[CellKey, FoldedRun]) -> list[tuple[str, int | None]]:
    """The (row, FC width) pairs tracked: :data:`ROWS` in order, then any other row; widths ascending."""
    pairs = {(key.row, key.fc) for key in cells}
    order = {row: i for i, row in enumerate(ROWS)}
    return sorted(pairs, key=lambda p: (order.get(p[0], len(order)), p[0], p[1] or 0))


def _cell(cells: Mapping[CellKey, FoldedRun], row: str, fc: int | None, setting: str) -> FoldedRun | None:
    return cells.get(CellKey(TABLE, row, fc, None, setting=setting))


def _estimate(cell: FoldedRun | None, metric: str) -> Estimate | Marker:
    if cell is None or metric not in cell.metrics:
        return MISSING
    return cell.metrics[metric]


def _shown(value: Estimate | Marker, number_format: str, *, signed: bool = False) -> Value:
    """``81.20 ± 2.31, n=3`` (``+3.10 ± ...`` where ``signed``; ``n=1``: no interval), or the marker."""
    if isinstance(value, Marker):
        return value
    text = format(float(value), ("+" if signed else "") + number_format)
    if value.half_width == value.half_width:
        text += f" ± {format(value.half_width, number_format)}"
    return f"{text}, n={value.n}"


def build_grid(cells: Mapping[CellKey, FoldedRun], number_formats: Mapping[str, str], metric: str) -> Table:
    """``metric`` (a Table 1 metric, %) of every row (lines) in every setting (columns)."""
    settings = settings_of(cells)
    pct = number_formats["percent"]  # the values are text already; a format marks the columns as measured
    columns = [Column("row", "Row", "Row", align="l")] + [Column(s.name, s.label, s.label, pct) for s in settings]
    rows = [
        [table1_row_label(row, fc)] + [_shown(_estimate(_cell(cells, row, fc, s.name), metric), pct) for s in settings]
        for row, fc in row_keys(cells)
    ]
    notes = [
        "Columns: facing spread (degrees either side of the front) and twins of the setting's ROM capture; each value is the "
        "mean over the folds of held-out performers ± the half-width of its two-sided 95% Student-t interval, and n the folds "
        "(a fold's training seeds, where it has several, are averaged first).",
    ]
    title = f"Robustness: {METRICS[metric]} of Table 1's rows and the information ladder across capture settings"
    return Table(f"robustness_{metric}", title, columns, rows, notes)


def paired_difference(minuend: FoldedRun | None, subtrahend: FoldedRun | None, metric: str) -> Estimate | Marker:
    """``minuend - subtrahend`` of ``metric`` fold by fold, over the folds both have (MISSING without one)."""
    if minuend is None or subtrahend is None:
        return MISSING
    first, second = minuend.values(metric), subtrahend.values(metric)
    folds = [fold for fold in first if fold in second]
    if not folds:
        return MISSING
    return Estimate(np.array([first[f] - second[f] for f in folds]), tuple(folds))


def _widest(cells: Mapping[CellKey, FoldedRun], row: str) -> int | None:
    widths = [key.fc for key in cells if key.row == row]
    return max(widths, key=lambda fc: fc or 0) if widths else None


def build_differences(cells: Mapping[CellKey, FoldedRun], number_formats: Mapping[str, str]) -> Table:
    """The :data:`DIFFERENCES` of MAP in every setting, paired by fold (rows at their widest FC)."""
    settings = settings_of(cells)
    columns = [
        Column("difference", "MAP difference (pp)", "MAP difference (pp)", align="l"),
        Column("isolates", "Isolates", "Isolates", align="l"),
    ]
    columns += [Column(s.name, s.label, s.label, number_formats["percent"]) for s in settings]
    rows = []
    for minuend, subtrahend, what in DIFFERENCES:
        first, second = _widest(cells, minuend), _widest(cells, subtrahend)
        label = f"{table1_row_label(minuend, first)} − {table1_row_label(subtrahend, second)}"
        values = [
            paired_difference(_cell(cells, minuend, first, s.name), _cell(cells, subtrahend, second, s.name), "map_pct") for s in settings
        ]
        rows.append([label, what] + [_shown(v, number_formats["percent"], signed=True) for v in values])
    notes = [
        "Each difference is taken fold by fold (the same held-out performers), then averaged with its 95% interval; n: the folds both rows have."
    ]
    return Table("robustness_differences", "Robustness: paired MAP differences between rows", columns, rows, notes)


def records(cells: Mapping[CellKey, FoldedRun]) -> list[dict[str, object]]:
    """One flat record per row and setting: the metrics with interval, n and per-fold values, and the runs."""
    out = []
    for row, fc in row_keys(cells):
        for setting in settings_of(cells):
            cell = _cell(cells, row, fc, setting.name)
            record: dict[str, object] = {
                "row": table1_row_label(row, fc),
                "fc": fc,
                "setting": setting.name,
                "facing_spread_deg": setting.facing_spread_deg,
                "twins": setting.twins,
            }
            for metric in ("map_pct", "accuracy_pct", "pair_merged_accuracy_pct"):
                record |= with_interval(metric, _estimate(cell, metric))
            record |= provenance(cell)
            out.append(record)
    return out


def plot(cells: Mapping[CellKey, FoldedRun], path: Path, *, footer: str, dpi: int) -> Path:
    """MAP (%) against facing spread (degrees): one colour per row, natural twins a solid line, exact
    twins dashed with hollow markers; error bars the 95% intervals over folds."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 5.6))
    constrained(fig)
    settings = settings_of(cells)
    spreads = sorted({s.facing_spread_deg for s in settings})
    step = (max(spreads) - min(spreads)) / 150 if len(spreads) > 1 else 1.0  # a small offset per row, so the bars do not overlap
    keys = row_keys(cells)
    colours = plt.get_cmap("tab10")
    for index, (row, fc) in enumerate(keys):
        for twins, style, face in (("natural", "-", None), ("exact", "--", "none")):
            points = []
            for setting in (s for s in settings if s.twins == twins):
                value = _estimate(_cell(cells, row, fc, setting.name), "map_pct")
                if not isinstance(value, Marker):
                    error = value.half_width if value.half_width == value.half_width else 0.0
                    points.append((setting.facing_spread_deg, float(value), error))
            if not points:
                continue
            x, y, error = (np.array(v, dtype=np.float64) for v in zip(*points, strict=True))
            ax.errorbar(
                x + (index - (len(keys) - 1) / 2) * step,
                y,
                yerr=error,
                color=colours(index),
                linestyle=style,
                marker="o" if twins == "natural" else "s",
                markerfacecolor=face,
                capsize=3,
                label=f"{table1_row_label(row, fc)}" + (" (exact twins)" if twins == "exact" else ""),
            )
    ax.set_xticks(spreads)
    ax.set_xlabel("facing spread (degrees either side of the front; 180 = every way)")
    ax.set_ylabel("test MAP % (mean over folds, 95% interval)")
    ax.set_title("Robustness: Table 1's rows and the information ladder against the capture's facing spread")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="best")
    return save(fig, path, footer=footer, dpi=dpi)


def write(
    cells: Mapping[CellKey, FoldedRun], number_formats: Mapping[str, str], label: ReportLabel, out_dir: Path, *, dpi: int
) -> tuple[list[Path], str]:
    """Write :data:`FILES` and :data:`FIGURE` into ``out_dir``; returns (the files, the index's Markdown section)."""
    grids = [build_grid(cells, number_formats, metric) for metric in METRICS] + [build_differences(cells, number_formats)]
    markdown = "\n".join(formats.to_markdown(grid, label=label.markdown(TABLE) if i == 0 else "") for i, grid in enumerate(grids))
    (out_dir / FILES[0]).write_text(markdown, encoding="utf-8")
    (out_dir / FILES[1]).write_text(formats.to_csv(records(cells)), encoding="utf-8")
    figure = plot(cells, out_dir / FIGURE, footer=label.footer(), dpi=dpi)
    section = [
        "## Robustness study",
        "",
        f"Table 1's rows and the information ladder on ROM captures made with other facing spreads and twins: [Markdown]({FILES[0]}), [CSV]({FILES[1]}).",
        "",
        READING,
        "",
        formats.to_markdown(grids[0], label="", heading="###"),
        f"![Robustness: MAP against facing spread]({FIGURE})",
        "",
    ]
    return [out_dir / FILES[0], out_dir / FILES[1], figure], "\n".join(section)
