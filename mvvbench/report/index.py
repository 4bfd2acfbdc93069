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
class FoldFigure:
    """A figure drawn for one fold: the fold, its caption (``fold 0 (ballet_1)``), its file or None when not drawn."""

    fold: str
    caption: str
    path: Path | None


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
    "Student-t interval. Figs. 6 and 7 are drawn for every fold; fig. 4 and the volume pictures show the run of the "
    "paper's own split (else the last fold)."
)
FIGURES = {  # key -> title; fig. 4 is one file, figs. 6 and 7 one per fold
    "fig4": "Fig. 4: confusion matrices of the four Table 1 descriptors (rows normalised)",
    "fig6": "Fig. 6: per-frame position and angle error of each Table 2 method",
    "fig7": "Fig. 7: estimated skeletons (red) against ground truth (green) over a camera image",
}


def write_index(
    out_dir: Path,
    label: ReportLabel,
    runs: TrackedRuns,
    tables: list[Table],
    figures: dict[str, object],
    omissions: Sequence[Omission],
    *,
    sections: Sequence[str] = (),
) -> Path:
    """Write ``out_dir/index.md``: the label, the rule, the tables inline with links to their files,
    the figures drawn, further studies' ``sections`` (Markdown: ``report.robustness``'s,
    ``report.learning_curve``'s), and why any figure was not drawn."""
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
    lines.append(
        "- The paper's findings (primary comparisons, Holm verdicts, secondary comparisons): [Markdown](findings.md), [CSV](findings.csv)"
    )
    lines.append("")
    lines += [to_markdown(table, label="", heading="###") for table in tables]
    lines += ["## Figures", ""]
    if "config" in figures:
        lines += [f"Figs. 6 and 7 and the volume pictures show the Table 2 configuration {figures['config']}.", ""]
    for key, title in FIGURES.items():
        drawn = figures.get(key)
        if isinstance(drawn, Path):
            lines += [f"### {title}", "", f"![{title}]({drawn.relative_to(out_dir).as_posix()})", ""]
        elif isinstance(drawn, list) and any(f.path is not None for f in drawn):
            lines += [f"### {title}", "", "One figure per fold: " + ", ".join(f.caption for f in drawn if f.path is not None) + ".", ""]
            for f in drawn:
                if f.path is not None:
                    lines += [
                        f"#### {title.split(':')[0]}, {f.caption}",
                        "",
                        f"![{title}, {f.caption}]({f.path.relative_to(out_dir).as_posix()})",
                        "",
                    ]
    volume = figures.get("volume") or []
    if volume:
        lines += ["### Volume: PVH and spherical histograms of one test frame", ""]
        for picture in volume:
            lines += [f"![{picture.stem}]({picture.relative_to(out_dir).as_posix()})", ""]
    lines += list(sections)
    if omissions:
        lines += ["## Not drawn", ""] + [f"- {o.figure}: {o.reason}" for o in omissions] + [""]
    path = out_dir / "index.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
