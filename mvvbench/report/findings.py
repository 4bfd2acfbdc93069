"""The paper's findings, each with a verdict computed from the cross-validated cells.

A comparison of two cells pairs their folds: per fold the difference ``better - worse`` of one
metric, signed so that a positive difference supports the paper, then the mean difference and
its two-sided 95% Student-t interval (``report.folds``). The comparison *reproduces* the claim
when the whole interval is above 0, *contradicts* it when the whole interval is below 0, and is
*undecided* otherwise (or with fewer than two folds). A finding made of several comparisons
(e.g. "dynamic thresholding lowers every error") is reproduced when all of them are,
contradicted when any is, and undecided otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvvbench.report.folds import FoldedRun, interval_half_width
from mvvbench.report.store import CellKey
from mvvbench.report.tables import Column, Table, fc_label

REPRODUCED, CONTRADICTED, UNDECIDED = "reproduced", "contradicted", "undecided"
FLOOR_METHODS = frozenset({"MEAN", "ORACLE"})
EMBEDDINGS = ("NN", "PLE", "GP", "GPLVM")
NLE = ("GP", "GPLVM")


@dataclass(frozen=True)
class Comparison:
    """One paired comparison: ``difference`` (mean over folds, in the metric's units) ± ``half_width``."""

    text: str
    difference: float
    half_width: float
    folds: int

    @property
    def verdict(self) -> str:
        if self.folds < 2 or not np.isfinite(self.half_width):
            return UNDECIDED
        if self.difference - self.half_width > 0:
            return REPRODUCED
        if self.difference + self.half_width < 0:
            return CONTRADICTED
        return UNDECIDED


@dataclass(frozen=True)
class Finding:
    claim: str
    comparisons: list[Comparison]

    @property
    def verdict(self) -> str:
        verdicts = [c.verdict for c in self.comparisons]
        if not verdicts:
            return UNDECIDED
        if CONTRADICTED in verdicts:
            return CONTRADICTED
        return REPRODUCED if all(v == REPRODUCED for v in verdicts) else UNDECIDED


def compare(better: FoldedRun | None, worse: FoldedRun | None, metric: str, *, lower_is_better: bool, text: str) -> Comparison | None:
    """``better`` against ``worse`` on ``metric`` over their common folds (None if either is missing)."""
    if better is None or worse is None:
        return None
    a, b = better.values(metric), worse.values(metric)
    folds = sorted(set(a) & set(b))
    if not folds:
        return None
    diffs = np.array([a[f] - b[f] for f in folds]) * (-1.0 if lower_is_better else 1.0)
    return Comparison(text, float(diffs.mean()), interval_half_width(diffs), len(folds))


def _widest(cells: dict[CellKey, FoldedRun], row: str) -> FoldedRun | None:
    keys = sorted((k for k in cells if k.row == row), key=lambda k: k.fc or 0)
    return cells[keys[-1]] if keys else None


def _present(*comparisons: Comparison | None) -> list[Comparison]:
    return [c for c in comparisons if c is not None]


def table1_findings(cells: dict[CellKey, FoldedRun]) -> list[Finding]:
    """DA2 > DA1, FC2 + SVM > softmax, CNN1 > DFT: test MAP of the widest FC."""
    da1, da2, svm, dft = (_widest(cells, r) for r in ("CNN1+DA1", "CNN1+DA2", "CNN1+DA2+SVM", "DFT+SVM"))
    kw = {"lower_is_better": False}
    return [
        Finding("DA2 beats DA1 (Table 1)", _present(compare(da2, da1, "map_pct", text="CNN1+DA2 - CNN1+DA1, MAP %", **kw))),
        Finding(
            "An SVM on FC2 beats CNN1's softmax (Table 1)",
            _present(compare(svm, da2, "map_pct", text="CNN1+DA2+SVM - CNN1+DA2, MAP %", **kw)),
        ),
        Finding(
            "CNN1 beats the DFT baseline (Table 1)", _present(compare(svm, dft, "map_pct", text="CNN1+DA2+SVM - DFT+SVM, MAP %", **kw))
        ),
    ]


def _cell(cells: dict[CellKey, FoldedRun], method: str, fc: int, dynthresh: bool) -> FoldedRun | None:
    return cells.get(CellKey("table2", method, fc, dynthresh))


def table2_findings(cells: dict[CellKey, FoldedRun]) -> list[Finding]:
    """Dynamic thresholding, REG's accuracy and smoothness, NLE's smoothness, 1K for NLE."""
    methods = sorted({k.row for k in cells} - FLOOR_METHODS)
    fcs = sorted({k.fc for k in cells if k.fc is not None})
    configs = [(fc, d) for fc in fcs for d in (False, True)]
    dyn = []
    for method in methods:
        for fc in fcs:
            on, off = _cell(cells, method, fc, True), _cell(cells, method, fc, False)
            for metric, unit in (("position_error_mm", "mm"), ("angle_error_deg", "deg")):
                if method == "REG" and metric == "angle_error_deg":
                    continue
                dyn.append(compare(on, off, metric, lower_is_better=True, text=f"{method} FC {fc_label(fc)}: off - on, {unit}"))
    accurate, rough, smooth, nle_1k = [], [], [], []
    for fc, d in configs:
        where = f"FC {fc_label(fc)}, DynThrs {'on' if d else 'off'}"
        reg = _cell(cells, "REG", fc, d)
        others = [m for m in methods if m != "REG"]
        for m in others:
            other = _cell(cells, m, fc, d)
            accurate.append(compare(reg, other, "position_error_mm", lower_is_better=True, text=f"{where}: {m} - REG, mm"))
            rough.append(compare(other, reg, "temporal_jitter_mm", lower_is_better=True, text=f"{where}: REG - {m} jitter, mm"))
        for nle in NLE:
            for m in (m for m in methods if m not in NLE):
                smooth.append(
                    compare(
                        _cell(cells, nle, fc, d),
                        _cell(cells, m, fc, d),
                        "temporal_jitter_mm",
                        lower_is_better=True,
                        text=f"{where}: {m} - {nle} jitter, mm",
                    )
                )
    if len(fcs) >= 2:
        small, large = fcs[0], fcs[-1]
        for nle in NLE:
            for d in (False, True):
                nle_1k.append(
                    compare(
                        _cell(cells, nle, small, d),
                        _cell(cells, nle, large, d),
                        "position_error_mm",
                        lower_is_better=True,
                        text=f"{nle}, DynThrs {'on' if d else 'off'}: FC {fc_label(large)} - FC {fc_label(small)}, mm",
                    )
                )
    return [
        Finding("Dynamic thresholding lowers every error (Table 2)", _present(*dyn)),
        Finding("REG is the most accurate method (Table 2, MPJPE)", _present(*accurate)),
        Finding("REG is the least temporally consistent (Table 2, jitter)", _present(*rough)),
        Finding("NLE (GP, GP-LVM) is the smoothest (Table 2, jitter)", _present(*smooth)),
        Finding("The smaller FC (1K) is best for NLE (Table 2, MPJPE)", _present(*nle_1k)),
    ]


_NOTE = (
    "Each comparison pairs the two cells fold by fold and takes the 95% Student-t interval of the mean "
    "difference: reproduced when it lies wholly above 0, contradicted when wholly below, undecided otherwise. "
    "A finding with several comparisons is reproduced when all are, contradicted when any is."
)


def all_findings(table1: dict[CellKey, FoldedRun], table2: dict[CellKey, FoldedRun]) -> list[Finding]:
    return table1_findings(table1) + table2_findings(table2)


def build_findings_summary(findings: list[Finding]) -> Table:
    """One row per finding: its verdict and how its comparisons came out."""
    columns = [
        Column("finding", "Finding (paper)", "Finding (paper)", align="l"),
        Column("verdict", "Verdict", "Verdict", align="l"),
        Column("counts", "Comparisons reproduced / contradicted / undecided", "Repr. / contr. / undec.", align="l"),
    ]
    rows = []
    for finding in findings:
        verdicts = [c.verdict for c in finding.comparisons]
        counts = " / ".join(str(verdicts.count(v)) for v in (REPRODUCED, CONTRADICTED, UNDECIDED))
        rows.append([finding.claim, finding.verdict, counts if verdicts else "no cells to compare"])
    notes = [_NOTE, "Every comparison, with its difference and interval, is in findings.md."]
    return Table("findings_summary", "The paper's findings, decided from the cross-validation intervals", columns, rows, notes)


def build_findings(findings: list[Finding], formats: dict[str, str]) -> Table:
    """One row per comparison, under its finding."""
    columns = [
        Column("finding", "Finding (paper)", "Finding (paper)", align="l"),
        Column("comparison", "Comparison (positive supports the paper)", "Comparison", align="l"),
        Column("difference", "Difference (mean ± 95%)", "Difference", align="l"),
        Column("folds", "Folds", "Folds"),
        Column("verdict", "Verdict", "Verdict", align="l"),
    ]
    number = formats.get("position_mm", ".1f")
    rows = []
    for finding in findings:
        for i, c in enumerate(finding.comparisons):
            interval = f"{c.difference:{number}}" + (f" ± {c.half_width:{number}}" if np.isfinite(c.half_width) else "")
            rows.append([finding.claim if i == 0 else "", c.text, interval, str(c.folds), c.verdict])
    return Table("findings", "The paper's findings: every comparison", columns, rows, [_NOTE])
