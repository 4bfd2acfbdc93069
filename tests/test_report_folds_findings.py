"""Cross-validated cells in the report: means with 95% intervals, and verdicts on the paper's findings."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from mvvbench.report.findings import CONTRADICTED, REPRODUCED, UNDECIDED, table1_findings, table2_findings
from mvvbench.report.folds import Estimate, fold_cells
from mvvbench.report.formats import to_markdown
from mvvbench.report.store import CellKey, CellRun
from mvvbench.report.tables import build_ladder

FORMATS = {"percent": ".2f", "angle_deg": ".2f", "position_mm": ".1f", "variance": ".3g"}


def run(
    row: str,
    fold: str,
    *,
    table: str = "table1",
    fc: int | None = 1024,
    dynthresh: bool | None = None,
    paper_split: bool = False,
    **metrics: float,
) -> CellRun:
    return CellRun(
        run_id=f"{row}-{fc}-{dynthresh}-{fold}",
        run_name=row,
        key=CellKey(table, row, fc, dynthresh, fold),
        sweep=None,
        start_ms=0,
        end_ms=1,
        profile="quick",
        git_commit="c0ffee",
        capture_path="",
        params={"fold": fold, "paper_split": "true" if paper_split else "false"},
        metrics=metrics,
    )


def cells_of(*runs: CellRun) -> dict[CellKey, CellRun]:
    return {r.key: r for r in runs}


def test_folds_hold_out_contiguous_groups_that_cover_every_name_once() -> None:
    from mvvbench.models.data import held_out_names  # torch and lightning: imported here, not by the report tests

    names = [f"p{i:02d}" for i in range(12)]
    groups = [held_out_names(names, f, 5, 2) for f in range(5)]
    assert sorted(sum(groups, [])) == names
    assert [len(g) for g in groups] == [3, 3, 2, 2, 2]
    assert held_out_names(names, "paper", 5, 2) == groups[-1] == ["p10", "p11"]
    with pytest.raises(ValueError, match="fold"):
        held_out_names(names, 5, 5, 2)


def test_a_cell_is_the_mean_over_its_folds_with_a_student_t_interval() -> None:
    values = [60.0, 64.0, 58.0, 66.0, 62.0]
    folded = fold_cells(cells_of(*(run("DFT+SVM", str(f), fc=None, map_pct=v) for f, v in enumerate(values))))
    (cell,) = folded.values()
    estimate = cell.metrics["map_pct"]
    assert isinstance(estimate, Estimate) and estimate.n == 5
    assert float(estimate) == pytest.approx(np.mean(values))
    expected = stats.t.ppf(0.975, 4) * np.std(values, ddof=1) / np.sqrt(5)
    assert estimate.half_width == pytest.approx(expected)


def test_the_paper_split_run_draws_the_figures_but_a_numbered_fold_alone_counts_once() -> None:
    runs = [run("DFT+SVM", str(f), fc=None, paper_split=(f == 4), map_pct=float(f)) for f in range(5)]
    (cell,) = fold_cells(cells_of(*runs)).values()
    assert cell.figure_run is runs[4]
    assert float(cell.metrics["map_pct"]) == pytest.approx(2.0)


def test_one_fold_gives_a_mean_without_an_interval_and_renders_without_plus_minus() -> None:
    folded = fold_cells(cells_of(run("JOINTS+SVM", "paper", fc=None, train_map_pct=99.0, map_pct=97.5)))
    table = build_ladder(folded, FORMATS)
    text = to_markdown(table, label="")
    assert "| JOINTS+SVM | ground-truth joints (ceiling) | 99.00 | 97.50 |" in text


def test_intervals_render_in_the_table() -> None:
    runs = [run("DFT+SVM", str(f), fc=None, train_map_pct=90.0 + f, map_pct=60.0 + f) for f in range(3)]
    text = to_markdown(build_ladder(fold_cells(cells_of(*runs)), FORMATS), label="")
    half = stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)
    assert f"61.00 ± {half:.2f}" in text


def test_a_finding_is_reproduced_contradicted_or_undecided_by_its_paired_interval() -> None:
    folds = range(5)
    da1 = [run("CNN1+DA1", str(f), map_pct=50.0 + f) for f in folds]
    da2 = [run("CNN1+DA2", str(f), map_pct=55.0 + f + 0.1 * (-1) ** f) for f in folds]  # +5 every fold
    svm = [run("CNN1+DA2+SVM", str(f), map_pct=54.0 + f + 0.1 * (-1) ** f) for f in folds]  # -1 every fold
    dft = [run("DFT+SVM", str(f), fc=None, map_pct=54.0 + f + 3 * (-1) ** f) for f in folds]  # 0 +- 3
    findings = {f.claim: f for f in table1_findings(fold_cells(cells_of(*da1, *da2, *svm, *dft)))}
    assert findings["DA2 beats DA1 (Table 1)"].verdict == REPRODUCED
    assert findings["An SVM on FC2 beats CNN1's softmax (Table 1)"].verdict == CONTRADICTED
    assert findings["CNN1 beats the DFT baseline (Table 1)"].verdict == UNDECIDED


def test_dynamic_thresholding_must_lower_every_error_to_be_reproduced() -> None:
    runs = []
    for f in range(3):
        for d, shift in ((False, 10.0), (True, 0.0)):
            runs.append(
                run("NN", str(f), table="table2", dynthresh=d, position_error_mm=100 + shift + f, angle_error_deg=20 + shift / 10 + f)
            )
            runs.append(run("REG", str(f), table="table2", dynthresh=d, position_error_mm=90 + shift + f))
    findings = {f.claim: f for f in table2_findings(fold_cells(cells_of(*runs)))}
    assert findings["Dynamic thresholding lowers every error (Table 2)"].verdict == REPRODUCED
    assert len(findings["Dynamic thresholding lowers every error (Table 2)"].comparisons) == 3
    assert findings["REG is the most accurate method (Table 2, MPJPE)"].verdict == REPRODUCED
