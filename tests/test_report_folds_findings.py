"""Cross-validated cells in the report: means with 95% intervals, per-fold values, and the Holm verdicts on the paper's findings."""

from __future__ import annotations

import numpy as np
import pytest
from config_support import table2_declaration
from scipy import stats

from mvvbench.report.findings import CONTRADICTED, REPRODUCED, UNDECIDED, all_findings, build_findings_summary
from mvvbench.report.folds import Estimate, fold_cells
from mvvbench.report.formats import to_csv, to_markdown
from mvvbench.report.inference import minimum_detectable_effect
from mvvbench.report.store import CellKey, CellRun
from mvvbench.report.tables import MISSING, build_ladder, build_table2_folds, table1_records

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
        params={"fold": fold, "paper_split": "true" if paper_split else "false"} | (table2_declaration(row) if table == "table2" else {}),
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


def test_a_folds_training_seeds_average_into_one_value_so_seeds_are_not_counted_as_folds() -> None:
    from dataclasses import replace

    seeded = []
    for fold, values in enumerate([(70.0, 72.0, 74.0), (60.0, 62.0, 64.0), (80.0, 80.0, 80.0)]):
        for seed, value in enumerate(values):
            base = run("CNN1+DA2", str(fold), map_pct=value)
            seeded.append(replace(base, run_id=f"{base.run_id}-s{seed}", key=replace(base.key, seed=str(seed))))
    (cell,) = fold_cells(cells_of(*seeded)).values()
    assert cell.seeds == ["0", "1", "2"]
    assert cell.values("map_pct") == {"0": 72.0, "1": 62.0, "2": 80.0}
    estimate = cell.metrics["map_pct"]
    assert estimate.n == 3 and float(estimate) == pytest.approx(np.mean([72.0, 62.0, 80.0]))
    assert cell.by_fold["1"].run_id.endswith("-s0")  # figures and provenance read the lowest seed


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


def table1_cells(differences: dict[str, list[float]]) -> dict[CellKey, CellRun]:
    """Table 1 at FC 4K over len(folds) folds: CNN1+DA1 at 50 + fold, every other row its per-fold
    difference from the row it is compared with (``DA2``: from DA1, ``SVM``: from DA2, ``DFT``: SVM minus it)."""
    runs = []
    for f, (d_da2, d_svm, d_dft) in enumerate(zip(differences["DA2"], differences["SVM"], differences["DFT"], strict=True)):
        da1 = 50.0 + f
        runs += [
            run("CNN1+DA1", str(f), fc=4096, map_pct=da1),
            run("CNN1+DA2", str(f), fc=4096, map_pct=da1 + d_da2),
            run("CNN1+DA2+SVM", str(f), fc=4096, map_pct=da1 + d_da2 + d_svm),
            run("DFT+SVM", str(f), fc=None, map_pct=da1 + d_da2 + d_svm - d_dft),
        ]
    return fold_cells(cells_of(*runs))


def table2_cells(position, velocity=lambda method, fold: 5.0, *, fcs=(1024, 4096), folds=5, methods=("NN", "GP", "REG")):
    """Table 2 cells from ``position(method, fc, dynthresh, fold)`` and ``velocity(method, fold)``."""
    runs = []
    for method in methods:
        for fc in fcs:
            for d in (False, True):
                for f in range(folds):
                    metrics = {"position_error_mm": position(method, fc, d, f), "velocity_error_mm": velocity(method, f)}
                    runs.append(run(method, str(f), table="table2", fc=fc, dynthresh=d, **metrics))
    return fold_cells(cells_of(*runs))


def by_claim(findings):
    return {f.claim.split(" (")[0]: f for f in findings}


def test_a_primary_comparison_that_survives_holm_decides_its_finding_by_its_sign() -> None:
    noise = [0.1, -0.1, 0.1, -0.1, 0.0]
    cells = table1_cells({"DA2": [5 + e for e in noise], "SVM": [-1 + e for e in noise], "DFT": [3 * (-1) ** f for f in range(5)]})
    findings = by_claim(all_findings(cells, {}))
    assert findings["DA2 beats DA1"].verdict == REPRODUCED
    assert findings["An SVM on FC2 beats CNN1's softmax"].verdict == CONTRADICTED
    assert findings["CNN1 beats the DFT baseline"].verdict == UNDECIDED
    assert findings["DA2 beats DA1"].primary.difference == pytest.approx(5.0)


def test_holm_leaves_undecided_a_finding_whose_p_values_only_pass_unadjusted() -> None:
    da2 = [2.0, 0.5, 1.8, 0.1, 1.6]  # mean 1.2, p about 0.03
    cells = table1_cells({"DA2": da2, "SVM": [0.5, -0.5, 0.3, -0.3, 0.0], "DFT": [1.0, -1.0, 0.5, -0.5, 0.0]})
    finding = by_claim(all_findings(cells, {}))["DA2 beats DA1"]
    assert 0.01 < finding.primary.p_value < 0.05, "reproduced by an unadjusted test"
    assert finding.holm_p == pytest.approx(8 * finding.primary.p_value), "the smallest of eight p-values is multiplied by 8"
    assert finding.verdict == UNDECIDED


def test_the_family_is_the_eight_findings_whatever_cells_are_missing() -> None:
    findings = all_findings({}, {})
    assert len(findings) == 8 and {f.family_size for f in findings} == {8}
    assert all(f.primary is None and f.verdict == UNDECIDED and f.holm_p == 1.0 for f in findings)


def test_mde_is_computed_at_alpha_over_eight_from_the_primary_folds() -> None:
    cells = table1_cells({"DA2": [2.0, 0.5, 1.8, 0.1, 1.6], "SVM": [0.0] * 5, "DFT": [0.0] * 5})
    finding = by_claim(all_findings(cells, {}))["DA2 beats DA1"]
    expected = minimum_detectable_effect(float(np.std([2.0, 0.5, 1.8, 0.1, 1.6], ddof=1)), 5, 0.05 / 8)
    assert finding.mde == pytest.approx(expected)
    assert finding.mde > finding.primary.difference, "an undecided finding whose effect is below what 5 folds can detect"


def test_table2_primary_comparisons_sit_at_the_widest_fc_with_dynthresh_on_and_are_fixed_in_advance() -> None:
    def position(method, fc, d, f):
        # NN is the method closest to REG; the declared rival is GP all the same.
        return {"REG": 80.0, "NN": 81.0, "GP": 120.0}[method] + (fc == 1024) * 3.0 + (not d) * 2.0 + 0.3 * (-1) ** f + 0.1 * f

    findings = by_claim(all_findings({}, table2_cells(position)))
    wide_on = CellKey("table2", "GP", 4096, True)
    assert findings["REG is the most accurate method"].primary.cells == (CellKey("table2", "REG", 4096, True), wide_on)
    assert findings["Dynamic thresholding lowers the error"].primary.cells == (wide_on, CellKey("table2", "GP", 4096, False))
    assert findings["The smaller FC is best for NLE"].primary.cells == (CellKey("table2", "GP", 1024, True), wide_on)
    assert findings["NLE"].primary.cells == (wide_on, CellKey("table2", "NN", 4096, True))
    assert findings["REG is the least temporally consistent"].primary.cells == (wide_on, CellKey("table2", "REG", 4096, True))
    assert findings["REG is the most accurate method"].primary.difference == pytest.approx(40.0)
    assert findings["The smaller FC is best for NLE"].verdict == CONTRADICTED, "1K is 3 mm worse in every fold"
    assert findings["NLE"].primary.metric == "velocity_error_mm"


def test_secondary_comparisons_decide_nothing() -> None:
    def position(method, fc, d, f):
        if (method, fc) == ("GP", 4096):  # the primary: DynThrs changes nothing beyond noise
            return 100.0 + (0.5 if d else -0.5) * (-1) ** f
        return 100.0 + (8.0 if d else 0.0) + 0.2 * (-1) ** f  # everywhere else DynThrs is clearly worse

    finding = by_claim(all_findings({}, table2_cells(position)))["Dynamic thresholding lowers the error"]
    assert finding.verdict == UNDECIDED
    assert finding.secondary and all(c.difference + c.half_width < 0 for c in finding.secondary if c.metric == "position_error_mm")
    assert finding.primary not in finding.secondary


def test_one_fc_width_leaves_the_small_fc_finding_undecided_and_says_why() -> None:
    findings = by_claim(all_findings({}, table2_cells(lambda m, fc, d, f: 100.0 + f, fcs=(4096,))))
    finding = findings["The smaller FC is best for NLE"]
    assert finding.primary is None and finding.verdict == UNDECIDED and finding.absent == "needs two FC widths"


def test_summary_shows_primary_test_verdict_mde_and_the_papers_effect() -> None:
    cells = table1_cells({"DA2": [2.0, 0.5, 1.8, 0.1, 1.6], "SVM": [7.0, 6.8, 7.2, 7.1, 6.9], "DFT": [0.0] * 5})
    findings = all_findings(cells, {})
    text = to_markdown(build_findings_summary(findings, FORMATS), label="")
    da = by_claim(findings)["DA2 beats DA1"]
    row = next(line for line in text.splitlines() if line.startswith("| DA2 beats DA1"))
    cells_shown = [c.strip() for c in row.strip("|").split(" | ")]
    assert cells_shown[1] == "FC 4K: CNN1+DA2 - CNN1+DA1, MAP %"
    assert cells_shown[2] == f"+1.20 ± {da.primary.half_width:.2f}" and cells_shown[3] == "5"
    assert cells_shown[4:7] == [f"{da.primary.p_value:.3f}", f"{da.holm_p:.3f}", "undecided"]
    assert cells_shown[7:] == [f"{da.mde:.2f} pp", "+3.42 pp"]
    svm = next(line for line in text.splitlines() if line.startswith("| An SVM"))
    assert "| reproduced |" in svm and svm.endswith("| +7.02 pp |")
    assert "| not in the text we have |" in next(line for line in text.splitlines() if line.startswith("| REG is the most"))


def test_csv_table_carries_interval_n_and_fold_values() -> None:
    values = [60.0, 64.0, 58.0]
    folded = fold_cells(cells_of(*(run("DFT+SVM", str(f), fc=None, map_pct=v, accuracy_pct=v - 1) for f, v in enumerate(values))))
    (record,) = [r for r in table1_records(folded) if r["row"] == "DFT+SVM"]
    assert record["map_pct"] == pytest.approx(np.mean(values))
    assert record["map_pct_ci95"] == pytest.approx(stats.t.ppf(0.975, 2) * np.std(values, ddof=1) / np.sqrt(3))
    assert record["map_pct_n"] == 3 and record["map_pct_folds"] == "60.0;64.0;58.0" and record["folds"] == "0;1;2"
    (missing,) = [r for r in table1_records(folded) if r["row"].endswith("CNN1+DA1")]
    assert [missing[f"map_pct{s}"] for s in ("", "_ci95", "_n", "_folds")] == [MISSING] * 4
    header = to_csv(table1_records(folded)).splitlines()[0].split(",")
    assert header[header.index("map_pct") : header.index("map_pct") + 4] == ["map_pct", "map_pct_ci95", "map_pct_n", "map_pct_folds"]


def test_the_per_fold_table_lists_every_fold_in_order_at_the_papers_configuration() -> None:
    cells = table2_cells(lambda m, fc, d, f: 100.0 + 10 * f + (fc == 1024) + (not d), folds=3, fcs=(1024, 4096), methods=("NN",))
    table = build_table2_folds(cells, FORMATS, "position_error_mm")
    assert [c.md for c in table.columns] == ["Method", "fold 0", "fold 1", "fold 2", "mean ± 95%"]
    rows = {row[0]: row for row in table.rows}
    assert rows["NN"][:4] == ["NN", 100.0, 110.0, 120.0] and float(rows["NN"][4]) == pytest.approx(110.0)
    assert rows["GP"][1:] == [MISSING] * 4, "a method without runs is missing, never filled in"
    assert "FC 4K, DynThrs on" in table.title


def test_fine_tuning_compares_reg_ft_with_reg_fold_by_fold_and_is_absent_without_reg_ft() -> None:
    from mvvbench.report.findings import build_fine_tuning

    plain = [run("REG", str(f), table="table2", dynthresh=True, position_error_mm=100.0 + f) for f in range(3)]
    tuned = [run("REG+FT", str(f), table="table2", dynthresh=True, position_error_mm=99.0 + f) for f in range(3)]
    assert build_fine_tuning(fold_cells(cells_of(*plain)), FORMATS) is None
    table = build_fine_tuning(fold_cells(cells_of(*plain, *tuned)), FORMATS)
    ((where, difference, n, _),) = table.rows
    assert where == "FC 1K, DynThrs on" and difference.startswith("+1.0") and n == "3"
