"""Cross-validated cells: the runs of one table cell over its folds, as a mean and a 95% interval.

A sweep runs each cell once per fold (param ``fold``: ``paper`` or ``0 .. k-1``). The tables show
the mean over folds with a two-sided 95% Student-t interval of that mean (n - 1 degrees of
freedom; no interval from one fold). Figures need one run: the run of the paper's own split
(param ``paper_split`` true, or ``fold=paper``), else the highest fold.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy import stats

from mvvbench.report.store import CellKey, CellRun

CONFIDENCE = 0.95


class Estimate(float):
    """A mean over folds that renders with its interval: ``float(e)`` is the mean.

    Attributes:
        half_width: half the 95% interval's width (NaN with fewer than 2 folds).
        n: how many folds it averages.
    """

    half_width: float
    n: int

    def __new__(cls, values: np.ndarray) -> Estimate:
        values = np.asarray(values, dtype=np.float64)
        estimate = super().__new__(cls, float(values.mean()))
        estimate.n = int(values.size)
        estimate.half_width = interval_half_width(values)
        return estimate

    @property
    def low(self) -> float:
        return float(self) - self.half_width

    @property
    def high(self) -> float:
        return float(self) + self.half_width


def interval_half_width(values: np.ndarray, confidence: float = CONFIDENCE) -> float:
    """Half-width of the two-sided Student-t interval of the mean of ``values`` (NaN for n < 2)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size < 2:
        return float("nan")
    sem = float(values.std(ddof=1)) / np.sqrt(values.size)
    return float(stats.t.ppf(0.5 + confidence / 2, values.size - 1)) * sem


def is_paper_split(run: CellRun) -> bool:
    """Whether ``run`` held out exactly the paper's test performers / sequence."""
    return run.params.get("paper_split", "").lower() == "true" or run.params.get("fold", "paper") == "paper"


@dataclass(frozen=True)
class FoldedRun:
    """One cell's runs over its folds; reads like a :class:`CellRun` whose metrics are fold means.

    Attributes:
        key: the cell's key with ``fold="all"``.
        by_fold: fold -> its run (one per fold; the paper split listed under its own fold).
    """

    key: CellKey
    by_fold: dict[str, CellRun] = field(repr=False)

    @property
    def folds(self) -> list[str]:
        return sorted(self.by_fold, key=_fold_order)

    @property
    def cv_runs(self) -> list[CellRun]:
        """The runs that form the cross-validation: the numbered folds, else the paper split alone."""
        numbered = [self.by_fold[f] for f in self.folds if f != "paper"]
        return numbered or [self.by_fold[f] for f in self.folds]

    @property
    def figure_run(self) -> CellRun:
        """The run figures show: the paper's split, else the highest fold."""
        paper = [self.by_fold[f] for f in self.folds if is_paper_split(self.by_fold[f])]
        return paper[0] if paper else self.by_fold[self.folds[-1]]

    def values(self, metric: str) -> dict[str, float]:
        """fold -> the metric of that cross-validation run (runs lacking it left out)."""
        runs = {f: r for f, r in self.by_fold.items() if r in self.cv_runs}
        return {f: float(r.metrics[metric]) for f, r in runs.items() if metric in r.metrics}

    @property
    def metrics(self) -> dict[str, Estimate]:
        names = {m for run in self.cv_runs for m in run.metrics}
        out = {}
        for name in sorted(names):
            values = [float(r.metrics[name]) for r in self.cv_runs if name in r.metrics]
            if len(values) == len(self.cv_runs):
                out[name] = Estimate(np.array(values))
        return out

    # What the tables' provenance columns read, as for one run.
    @property
    def params(self) -> dict[str, str]:
        return self.figure_run.params

    @property
    def run_id(self) -> str:
        return " ".join(r.run_id for r in self.cv_runs)

    @property
    def run_name(self) -> str:
        return self.figure_run.run_name

    @property
    def sweep(self):
        return self.figure_run.sweep

    @property
    def profile(self) -> str:
        return self.figure_run.profile

    @property
    def git_commit(self) -> str:
        return " ".join(sorted({r.git_commit for r in self.cv_runs if r.git_commit}))

    @property
    def capture_path(self) -> str:
        return self.figure_run.capture_path


def _fold_order(fold: str) -> tuple[int, int]:
    return (1, 0) if fold == "paper" else (0, int(fold)) if fold.isdigit() else (2, 0)


def fold_cells(cells: dict[CellKey, CellRun]) -> dict[CellKey, FoldedRun]:
    """Group the selected runs of one table by cell, across folds (keys get ``fold="all"``)."""
    grouped: dict[CellKey, dict[str, CellRun]] = {}
    for key, run in cells.items():
        grouped.setdefault(replace(key, fold="all"), {})[key.fold] = run
    return {key: FoldedRun(key, by_fold) for key, by_fold in grouped.items()}


def figure_cells(folded: dict[CellKey, FoldedRun]) -> dict[CellKey, CellRun]:
    """One run per cell for the figures (:attr:`FoldedRun.figure_run`)."""
    return {key: cell.figure_run for key, cell in folded.items()}
