"""The paper's findings, each decided by one primary comparison declared here, before any run.

A comparison of two cells pairs their folds: per fold the difference ``better - worse`` of one
metric, signed so that a positive difference supports the paper. Its mean, 95% Student-t
interval (``report.folds``) and two-sided paired t-test p-value (``report.inference``) follow.

Primary comparisons, at the paper's configuration (the widest FC width present, the paper's 4K;
Table 2 with DynThrs on, the paper's best configuration "4K+DynThrs"):

- DA2 beats DA1: CNN1+DA2 - CNN1+DA1, test MAP.
- An SVM on FC2 beats the softmax: CNN1+DA2+SVM - CNN1+DA2, test MAP.
- CNN1 beats DFT: CNN1+DA2+SVM - DFT+SVM, test MAP (the paper's "12% increase", sec. 4.2).
- Dynamic thresholding lowers the error: GP, DynThrs off - on, MPJPE. GP is eq. 15, the paper's
  own non-linear embedding P_nle, so the method is fixed in advance and not picked as the one
  thresholding helped most; MPJPE because every method has it (REG has no angle error).
- REG is the most accurate: GP - REG, MPJPE. The paper sets its two proposed estimators, P_nle
  and P_reg, against the baselines P_nn and P_ple (sec. 4.3.1), and its Table 2 numbers are not
  in the text we have, so no published runner-up can be named; the claim that matters is REG
  against the other proposed method. Choosing "the best other method" by its mean over the
  reported folds would pick the comparison on the data it is then tested on.
- REG is the least temporally consistent: REG - GP, velocity error. The paper's sentence
  contrasts REG with P_nle, "the strongest in this regard" (sec. 4.3.1, fig. 6).
- NLE is the smoothest: NN - GP, velocity error. NN is the plainest embedding: it answers a
  training frame each frame, so its estimate jumps; it is the baseline NLE's smoothness is
  measured against.
- The smaller FC is best for NLE: GP at the widest FC - GP at the smallest, MPJPE, DynThrs on
  (the paper: "1k (with dynamic thresholding) proves to be the best performing configuration").

``velocity_error_mm`` is the mean per-frame velocity error against the truth on root-relative,
yaw-aligned joint positions (mm per frame, lower is better).

Verdicts (``decide``): Holm-Bonferroni over the eight primary p-values at family-wise alpha
0.05. A finding is *reproduced* when Holm rejects and its mean difference is positive,
*contradicted* when Holm rejects and it is negative, *undecided* otherwise (fewer than two
folds, a missing cell: p counts as 1). Beside each verdict is its minimum detectable effect:
the smallest true mean difference its paired t-test detects with 80% power at alpha / 8 (the
level Holm's first step uses; a comparison with p below it is rejected whatever the others
do), given the observed SD of its per-fold differences and its number of folds. Every other
comparison the findings touch (other methods, FC widths, thresholds, the angle error) is
*secondary*: shown with its own unadjusted interval and p-value, deciding nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mvvbench.base.cell_names import fc_label
from mvvbench.report.folds import FoldedRun, interval_half_width
from mvvbench.report.inference import FAMILY_ALPHA, POWER, holm_adjusted, minimum_detectable_effect, paired_t_p_value
from mvvbench.report.store import CellKey
from mvvbench.report.tables import MISSING, PAPER_TABLE1_MAP_PCT, Column, Table, table2_method_of

REPRODUCED, CONTRADICTED, UNDECIDED = "reproduced", "contradicted", "undecided"
NLE = ("GP", "GPLVM")
NLE_PRIMARY = "GP"  # eq. 15: the paper's P_nle
SMOOTHNESS_BASELINE = "NN"
POSITION_METRIC = "position_error_mm"
TEMPORAL_METRIC = "velocity_error_mm"
NOT_PUBLISHED = "not in the text we have"


@dataclass(frozen=True)
class Comparison:
    """One paired comparison over the folds both cells have.

    Attributes:
        text: what is subtracted from what, in which units.
        metric: the metric compared (``map_pct``, ``position_error_mm`` ...).
        folds: (n,) the folds paired, in fold order.
        differences: (n,) per fold, signed so that positive supports the paper, in the metric's units.
        cells: the keys of the (better, worse) cells.
    """

    text: str
    metric: str
    folds: tuple[str, ...]
    differences: tuple[float, ...]
    cells: tuple[CellKey, CellKey]

    @property
    def n(self) -> int:
        return len(self.differences)

    @property
    def difference(self) -> float:
        return float(np.mean(self.differences))

    @property
    def half_width(self) -> float:
        return interval_half_width(np.array(self.differences))

    @property
    def sd(self) -> float:
        return float(np.std(self.differences, ddof=1)) if self.n >= 2 else math.nan

    @property
    def p_value(self) -> float:
        return paired_t_p_value(np.array(self.differences))


@dataclass(frozen=True)
class Finding:
    """A finding of the paper and the comparison that decides it.

    Attributes:
        claim: the paper's claim.
        declared: the primary comparison as declared (shown when its cells are missing too).
        primary: that comparison, or None when a cell of it has no FINISHED run.
        secondary: further comparisons, shown only.
        paper_effect: the paper's own difference for the primary comparison (signed alike), where published.
        holm_p: the primary's Holm-adjusted p-value (NaN until ``decide``).
        family_size: how many primary comparisons Holm corrected over (0 until ``decide``).
        absent: why ``primary`` is None.
    """

    claim: str
    declared: str
    primary: Comparison | None
    secondary: tuple[Comparison, ...] = ()
    paper_effect: float | None = None
    holm_p: float = math.nan
    family_size: int = 0
    absent: str = "a cell of it has no FINISHED run"

    @property
    def verdict(self) -> str:
        if self.primary is None or not self.holm_p <= FAMILY_ALPHA:
            return UNDECIDED
        return REPRODUCED if self.primary.difference > 0 else CONTRADICTED if self.primary.difference < 0 else UNDECIDED

    @property
    def mde(self) -> float:
        """Minimum detectable effect of the primary comparison (its units; NaN until ``decide``)."""
        if self.primary is None or self.family_size == 0:
            return math.nan
        return minimum_detectable_effect(self.primary.sd, self.primary.n, FAMILY_ALPHA / self.family_size)


def compare(better: FoldedRun | None, worse: FoldedRun | None, metric: str, *, lower_is_better: bool, text: str) -> Comparison | None:
    """``better`` against ``worse`` on ``metric`` over their common folds (None if either is missing)."""
    if better is None or worse is None:
        return None
    a, b = better.values(metric), worse.values(metric)
    folds = tuple(f for f in a if f in b)
    if not folds:
        return None
    sign = -1.0 if lower_is_better else 1.0
    return Comparison(text, metric, folds, tuple(sign * (a[f] - b[f]) for f in folds), (better.key, worse.key))


def decide(findings: list[Finding]) -> list[Finding]:
    """The findings with their Holm-adjusted p-values over the family ``findings`` (one primary each)."""
    adjusted = holm_adjusted([f.primary.p_value if f.primary is not None else math.nan for f in findings])
    return [replace(f, holm_p=p, family_size=len(findings)) for f, p in zip(findings, adjusted, strict=True)]


def secondary_comparisons(primary: Comparison | None, *comparisons: Comparison | None) -> tuple[Comparison, ...]:
    """The ``comparisons`` that exist and are not ``primary`` itself (same cells and metric)."""
    same = (primary.cells, primary.metric) if primary is not None else None
    return tuple(c for c in comparisons if c is not None and (c.cells, c.metric) != same)


def _paper_difference(better: str, worse: str) -> float:
    return PAPER_TABLE1_MAP_PCT[better] - PAPER_TABLE1_MAP_PCT[worse]


def table1_findings(cells: dict[CellKey, FoldedRun]) -> list[Finding]:
    """DA2 > DA1, FC2 + SVM > softmax, CNN1 > DFT: test MAP at the widest FC (others secondary); undecided until ``decide``."""
    fcs = sorted({k.fc for k in cells if k.fc is not None})
    wide = fcs[-1] if fcs else None
    where = f"FC {fc_label(wide)}" if wide is not None else "widest FC"

    def cell(row: str, fc: int | None) -> FoldedRun | None:
        return cells.get(CellKey("table1", row, None if row == "DFT+SVM" else fc, None))

    findings = []
    for claim, better, worse in (
        ("DA2 beats DA1 (Table 1)", "CNN1+DA2", "CNN1+DA1"),
        ("An SVM on FC2 beats CNN1's softmax (Table 1)", "CNN1+DA2+SVM", "CNN1+DA2"),
        ("CNN1 beats the DFT baseline (Table 1)", "CNN1+DA2+SVM", "DFT+SVM"),
    ):

        def at(fc: int | None, better: str = better, worse: str = worse) -> Comparison | None:
            label = f"FC {fc_label(fc)}" if fc is not None else "widest FC"
            return compare(cell(better, fc), cell(worse, fc), "map_pct", lower_is_better=False, text=f"{label}: {better} - {worse}, MAP %")

        primary = at(wide)
        findings.append(
            Finding(
                claim,
                f"{where}: {better} - {worse}, MAP %",
                primary,
                secondary_comparisons(primary, *(at(fc) for fc in reversed(fcs[:-1]))),
                paper_effect=_paper_difference(better, worse),
            )
        )
    return findings


def table2_findings(cells: dict[CellKey, FoldedRun]) -> list[Finding]:
    """Dynamic thresholding, REG's accuracy and roughness, NLE's smoothness, the small FC for NLE;
    undecided until ``decide``."""
    methods = sorted({k.row for k, run in cells.items() if not table2_method_of(run).is_reference})
    fcs = sorted({k.fc for k in cells if k.fc is not None})
    wide, small = (fcs[-1], fcs[0]) if fcs else (None, None)
    at_wide = f"FC {fc_label(wide)}, DynThrs on" if wide is not None else "widest FC, DynThrs on"

    def cell(method: str, fc: int | None, dynthresh: bool) -> FoldedRun | None:
        return cells.get(CellKey("table2", method, fc, dynthresh)) if fc is not None else None

    def position(better: FoldedRun | None, worse: FoldedRun | None, text: str) -> Comparison | None:
        return compare(better, worse, POSITION_METRIC, lower_is_better=True, text=text)

    def velocity(better: FoldedRun | None, worse: FoldedRun | None, text: str) -> Comparison | None:
        return compare(better, worse, TEMPORAL_METRIC, lower_is_better=True, text=text)

    gp = NLE_PRIMARY
    wide_fc, small_fc_text = (f"FC {fc_label(wide)}", f"FC {fc_label(small)}") if fcs else ("widest FC", "smallest FC")
    dyn_text = f"{gp}, {wide_fc}: DynThrs off - on, MPJPE mm"
    dyn = position(cell(gp, wide, True), cell(gp, wide, False), dyn_text)
    accurate = position(cell("REG", wide, True), cell(gp, wide, True), f"{at_wide}: {gp} - REG, MPJPE mm")
    rough = velocity(cell(gp, wide, True), cell("REG", wide, True), f"{at_wide}: REG - {gp}, velocity error mm/frame")
    smooth = velocity(
        cell(gp, wide, True), cell(SMOOTHNESS_BASELINE, wide, True), f"{at_wide}: {SMOOTHNESS_BASELINE} - {gp}, velocity error mm/frame"
    )
    fc_text = f"{gp}, DynThrs on: {wide_fc} - {small_fc_text}, MPJPE mm"
    small_fc = position(cell(gp, small, True), cell(gp, wide, True), fc_text) if len(fcs) >= 2 else None

    more_dyn, more_accurate, more_rough, more_smooth, more_fc = [], [], [], [], []
    for method in methods:
        for fc in fcs:
            on, off = cell(method, fc, True), cell(method, fc, False)
            more_dyn.append(position(on, off, f"{method}, FC {fc_label(fc)}: DynThrs off - on, MPJPE mm"))
            if method != "REG":
                angle = f"{method}, FC {fc_label(fc)}: DynThrs off - on, angle deg"
                more_dyn.append(compare(on, off, "angle_error_deg", lower_is_better=True, text=angle))
    for fc in fcs:
        for d in (True, False):
            where = f"FC {fc_label(fc)}, DynThrs {'on' if d else 'off'}"
            reg = cell("REG", fc, d)
            for m in (m for m in methods if m != "REG"):
                other = cell(m, fc, d)
                more_accurate.append(position(reg, other, f"{where}: {m} - REG, MPJPE mm"))
                more_rough.append(velocity(other, reg, f"{where}: REG - {m}, velocity error mm/frame"))
            for nle in NLE:
                for m in (m for m in methods if m not in NLE):
                    more_smooth.append(velocity(cell(nle, fc, d), cell(m, fc, d), f"{where}: {m} - {nle}, velocity error mm/frame"))
    if len(fcs) >= 2:
        for nle in NLE:
            for d in (True, False):
                text = f"{nle}, DynThrs {'on' if d else 'off'}: FC {fc_label(wide)} - FC {fc_label(small)}, MPJPE mm"
                more_fc.append(position(cell(nle, small, d), cell(nle, wide, d), text))
    return [
        Finding("Dynamic thresholding lowers the error (Table 2, MPJPE)", dyn_text, dyn, secondary_comparisons(dyn, *more_dyn)),
        Finding(
            "REG is the most accurate method (Table 2, MPJPE)",
            f"{at_wide}: {gp} - REG, MPJPE mm",
            accurate,
            secondary_comparisons(accurate, *more_accurate),
        ),
        Finding(
            "REG is the least temporally consistent (Table 2, velocity error)",
            f"{at_wide}: REG - {gp}, velocity error mm/frame",
            rough,
            secondary_comparisons(rough, *more_rough),
        ),
        Finding(
            "NLE (GP, GP-LVM) is the smoothest (Table 2, velocity error)",
            f"{at_wide}: {SMOOTHNESS_BASELINE} - {gp}, velocity error mm/frame",
            smooth,
            secondary_comparisons(smooth, *more_smooth),
        ),
        Finding(
            "The smaller FC is best for NLE (Table 2, MPJPE)",
            fc_text,
            small_fc,
            secondary_comparisons(small_fc, *more_fc),
            absent="a cell of it has no FINISHED run" if len(fcs) >= 2 else "needs two FC widths",
        ),
    ]


def all_findings(table1: dict[CellKey, FoldedRun], table2: dict[CellKey, FoldedRun]) -> list[Finding]:
    """The eight findings, decided together (Holm over their eight primary comparisons)."""
    return decide(table1_findings(table1) + table2_findings(table2))


_NOTES = [
    "Each finding is decided by one primary comparison declared in advance (mvvbench/report/findings.py says which and "
    "why), at the widest FC width tracked (the paper's 4K where a profile has it: the study's; the quick profile's "
    "widths 256 and 1K are the paper's 1K and 4K scaled down by 4, as its convolutions are) and, for Table 2, DynThrs on. Per fold the difference of the "
    "two cells, signed so that a positive difference supports the paper; the paired two-sided t-test of its mean over "
    f"the folds gives p. Holm-Bonferroni over the eight primary p-values (family-wise alpha {FAMILY_ALPHA}): reproduced "
    "when Holm rejects and the difference is positive, contradicted when it rejects and the difference is negative, "
    "undecided otherwise.",
    "The 95% interval beside the difference is the unadjusted Student-t interval over the folds (Table 1: groups of "
    "distinct held-out performers; Table 2: held-out sequences); it covers the spread over those folds, not repeated "
    "seeds within a fold.",
    f"MDE: the smallest true mean difference the paired t-test detects with {POWER:.0%} power at alpha / 8 (Holm's first "
    "step: a p-value below it is rejected whatever the others), given the observed SD of the per-fold differences and "
    "n. A finding that is undecided with an MDE larger than the paper's effect could not have been decided by these folds.",
    "The paper's effect is the difference of its published Table 1 MAP values (all at FC 4K); its Table 2 numbers are "
    "not in the text we have.",
    "Every other comparison these findings touch is secondary: listed in findings.md with its own unadjusted interval "
    "and p-value, deciding nothing.",
]


def _number(metric: str, formats: dict[str, str]) -> str:
    return formats.get("percent", ".2f") if metric.endswith("_pct") else formats.get("position_mm", ".1f")


def _interval(c: Comparison, number: str) -> str:
    return f"{c.difference:+{number}}" + (f" ± {c.half_width:{number}}" if np.isfinite(c.half_width) else "")


def _p(p: float, c: Comparison) -> str:
    if np.isfinite(p):
        return "< 0.001" if p < 0.001 else f"{p:.3f}"
    return "n < 2" if c.n < 2 else "no difference"


def _unit(metric: str) -> str:
    return "pp" if metric.endswith("_pct") else "mm"


def build_findings_summary(findings: list[Finding], formats: dict[str, str]) -> Table:
    """One row per finding: its primary comparison, the test, the Holm verdict, the MDE and the paper's effect."""
    columns = [
        Column("finding", "Finding (paper)", "Finding (paper)", align="l"),
        Column("primary", "Primary comparison (positive supports the paper)", "Primary comparison", align="l"),
        Column("difference", "Difference (mean ± 95%)", "Difference", align="l"),
        Column("n", "n", "n"),
        Column("p", "p", "p"),
        Column("holm_p", "Holm p", "Holm p"),
        Column("verdict", "Verdict", "Verdict", align="l"),
        Column("mde", f"MDE ({POWER:.0%} power)", "MDE"),
        Column("paper_effect", "Paper's effect", "Paper"),
    ]
    rows = []
    for f in findings:
        c = f.primary
        metric = c.metric if c is not None else ("map_pct" if "MAP" in f.declared else POSITION_METRIC)
        number = _number(metric, formats)
        paper = f"{f.paper_effect:+{number}} {_unit(metric)}" if f.paper_effect is not None else NOT_PUBLISHED
        if c is None:
            rows.append([f.claim, f.declared, f"not compared: {f.absent}", MISSING, MISSING, MISSING, f.verdict, MISSING, paper])
            continue
        mde = f"{f.mde:{number}} {_unit(metric)}" if np.isfinite(f.mde) else "n < 2" if c.n < 2 else "∞"
        holm = "not decided" if not np.isfinite(f.holm_p) else "< 0.001" if f.holm_p < 0.001 else f"{f.holm_p:.3f}"
        rows.append([f.claim, c.text, _interval(c, number), str(c.n), _p(c.p_value, c), holm, f.verdict, mde, paper])
    return Table("findings_summary", "The paper's findings, decided by their primary comparisons (Holm over eight)", columns, rows, _NOTES)


def build_primary_folds(findings: list[Finding], formats: dict[str, str]) -> Table:
    """The primary comparisons fold by fold: each fold's difference, in fold order."""
    columns = [
        Column("finding", "Finding (paper)", "Finding (paper)", align="l"),
        Column("primary", "Primary comparison", "Primary comparison", align="l"),
        Column("folds", "Difference per fold (fold: value)", "Per fold", align="l"),
    ]
    rows = []
    for f in findings:
        if f.primary is None:
            rows.append([f.claim, f.declared, MISSING])
            continue
        number = _number(f.primary.metric, formats)
        per_fold = "; ".join(f"{fold}: {d:+{number}}" for fold, d in zip(f.primary.folds, f.primary.differences, strict=True))
        rows.append([f.claim, f.primary.text, per_fold])
    notes = ["A fold far from the others (a held-out sequence the training ones do not cover, say) shows here first."]
    return Table("findings_folds", "Primary comparisons, fold by fold", columns, rows, notes)


def build_findings(findings: list[Finding], formats: dict[str, str]) -> Table:
    """The secondary comparisons, under their finding: unadjusted intervals and p-values that decide nothing."""
    columns = [
        Column("finding", "Finding (paper)", "Finding (paper)", align="l"),
        Column("comparison", "Secondary comparison (positive supports the paper)", "Comparison", align="l"),
        Column("difference", "Difference (mean ± 95%, unadjusted)", "Difference", align="l"),
        Column("folds", "n", "n"),
        Column("p", "p (unadjusted)", "p"),
    ]
    rows = []
    for finding in findings:
        for i, c in enumerate(finding.secondary):
            rows.append([finding.claim if i == 0 else "", c.text, _interval(c, _number(c.metric, formats)), str(c.n), _p(c.p_value, c)])
    notes = [
        "Secondary comparisons decide nothing: their intervals and p-values are unadjusted, and with so many of them "
        "some exclude 0 by chance. The verdicts are the primary comparisons' (summary above)."
    ]
    return Table("findings", "Secondary comparisons (shown, not counted)", columns, rows, notes)


FINE_TUNED = "REG+FT"  # the row conf/table2_method/reg_ft.yaml declares: CNN2 started from the ROM CNN1


def build_fine_tuning(cells: dict[CellKey, FoldedRun], formats: dict[str, str]) -> Table | None:
    """The paper's fine-tuning experiment (sec. 4.3: "negligible difference in final accuracy"): REG+FT
    against REG at every (FC, DynThrs) both have, MPJPE, unadjusted; None when no REG+FT cell is tracked.

    A claim of no difference is not one a t-test can reproduce, so this decides nothing: the
    interval says how large a difference the folds leave possible.
    """
    keys = sorted({(k.fc, k.dynthresh) for k in cells if k.row == FINE_TUNED and k.fc is not None}, key=lambda c: (c[0], c[1]))
    if not keys:
        return None
    columns = [
        Column("configuration", "Configuration", "Configuration", align="l"),
        Column("difference", "REG - REG+FT, MPJPE mm (mean ± 95%)", "REG - REG+FT", align="l"),
        Column("n", "n", "n"),
        Column("p", "p (unadjusted)", "p"),
    ]
    number = _number(POSITION_METRIC, formats)
    rows = []
    for fc, dynthresh in keys:
        where = f"FC {fc_label(fc)}, DynThrs {'on' if dynthresh else 'off'}"
        tuned, plain = cells.get(CellKey("table2", FINE_TUNED, fc, dynthresh)), cells.get(CellKey("table2", "REG", fc, dynthresh))
        c = compare(tuned, plain, POSITION_METRIC, lower_is_better=True, text=where)
        rows.append([where, MISSING, MISSING, MISSING] if c is None else [where, _interval(c, number), str(c.n), _p(c.p_value, c)])
    notes = ["Positive: fine-tuning from CNN1 lowers the error. The paper found a negligible difference; this decides nothing."]
    return Table("fine_tuning", "Fine-tuning CNN2 from CNN1 (sec. 4.3)", columns, rows, notes)


def findings_records(findings: list[Finding]) -> list[dict[str, object]]:
    """Every comparison as a flat record for CSV: the primary ones with their test and verdict, then the secondary ones."""
    records = []
    for f in findings:
        comparisons = [("primary", f.primary)] if f.primary is not None else []
        comparisons += [("secondary", c) for c in f.secondary]
        if f.primary is None:
            records.append(_record(f, "primary", None))
        records += [_record(f, role, c) for role, c in comparisons]
    return records


def _record(f: Finding, role: str, c: Comparison | None) -> dict[str, object]:
    primary = role == "primary"
    return {
        "finding": f.claim,
        "role": role,
        "comparison": c.text if c is not None else f.declared,
        "metric": c.metric if c is not None else "",
        "difference": c.difference if c is not None else MISSING,
        "difference_ci95": c.half_width if c is not None and c.n >= 2 else MISSING,
        "difference_n": c.n if c is not None else 0,
        "difference_folds": ";".join(repr(d) for d in c.differences) if c is not None else MISSING,
        "folds": ";".join(c.folds) if c is not None else "",
        "p": c.p_value if c is not None and np.isfinite(c.p_value) else MISSING,
        "holm_p": f.holm_p if primary and np.isfinite(f.holm_p) else MISSING,
        "verdict": f.verdict if primary else "",
        "mde": f.mde if primary and np.isfinite(f.mde) else MISSING,
        "paper_effect": f.paper_effect if primary and f.paper_effect is not None else MISSING,
    }
