"""``index.md``: the report's front page, with its label, the selection rule, and links to every output."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mvvbench.report.formats import to_markdown
from mvvbench.report.label import ReportLabel
from mvvbench.report.store import TrackedRuns
from mvvbench.report.tables import Table


@dataclass(frozen=True)
class Omission:
    """A figure not drawn, and why (its inputs are not in the store or on disk)."""

    figure: str
    reason: str


SELECTION_RULE = (
    "Each cell is one tracked child run (`mvvbench.role=cell`) with status FINISHED, keyed by "
    "(table, row, FC width, dynamic threshold, fold). Of the runs with the same key, the cell comes from the "
    "newest sweep (parent run with the latest start) that has a FINISHED run of it, and within that sweep "
    "from the run that ended last. FAILED, RUNNING and KILLED runs never count. A table reports one "
    "profile: that of its newest sweep unless `report.runs_profile` names one. A cell with no such run "
    "shows as missing (—); nothing is filled in. A table cell is the mean of its folds' runs with a 95% "
    "Student-t interval; the figures show the run of the paper's own split (the last fold)."
)
FIGURES = {
    "fig4": ("fig4_confusion.png", "Fig. 4: confusion matrices of the four Table 1 descriptors (rows normalised)"),
    "fig6": ("fig6_per_frame_error.png", "Fig. 6: per-frame position and angle error of each Table 2 method"),
    "fig7": ("fig7_skeletons.png", "Fig. 7: estimated skeletons (red) against ground truth (green) over a camera image"),
}


def write_index(
    out_dir: Path, label: ReportLabel, runs: TrackedRuns, tables: list[Table], figures: dict[str, object], omissions: Sequence[Omission]
) -> Path:
    """Write ``out_dir/index.md``: the label, the rule, the tables inline with links to their files,
    the figures drawn, and why any was not drawn."""
    lines = ["# mvvbench report", "", label.markdown(), "", "## How cells are chosen", "", SELECTION_RULE, ""]
    ignored = ", ".join(f"{n} {status}" for status, n in sorted(runs.ignored.items()))
    if ignored:
        lines += [f"Cell runs ignored because they did not finish: {ignored}.", ""]
    lines += ["## Tables", ""]
    for name, title in (
        ("table1", "Table 1: pose classification (MAP, accuracy; the paper's MAP beside ours)"),
        ("table2", "Table 2: pose estimation errors, and further metrics"),
    ):
        lines.append(f"- {title}: [Markdown]({name}.md), [LaTeX]({name}.tex), [CSV]({name}.csv)")
    lines.append("")
    lines += [to_markdown(table, label="", heading="###") for table in tables]
    lines += ["## Figures", ""]
    if "config" in figures:
        lines += [f"Figs. 6 and 7 and the volume pictures show the Table 2 configuration {figures['config']}.", ""]
    for key, (filename, title) in FIGURES.items():
        if isinstance(figures.get(key), Path):
            lines += [f"### {title}", "", f"![{title}]({filename})", ""]
    volume = figures.get("volume") or []
    if volume:
        lines += ["### Volume: PVH and spherical histograms of one test frame", ""]
        for picture in volume:
            lines += [f"![{picture.stem}]({picture.relative_to(out_dir).as_posix()})", ""]
    if omissions:
        lines += ["## Not drawn", ""] + [f"- {o.figure}: {o.reason}" for o in omissions] + [""]
    path = out_dir / "index.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
