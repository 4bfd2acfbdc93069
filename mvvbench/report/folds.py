"""Cross-validated cells: the runs of one table cell over its folds, as a mean and a 95% interval.

A sweep runs each cell once per fold (param ``fold``: ``paper`` or ``0 .. k-1``). The tables show
the mean over folds with a two-sided 95% Student-t interval of that mean (n - 1 degrees of
freedom; no interval from one fold). Figs. 6 and 7 are drawn once per fold; what needs one run
(the provenance columns, the figure configuration, the volume pictures) takes the run of the
paper's own split (param ``paper_split`` true, or ``fold=paper``), else the highest fold.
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
        fold_values: (n,) the value of each fold, in fold order.
        folds: (n,) the folds' names in the same order (empty when not given).
    """

    half_width: float
    n: int
    fold_values: tuple[float, ...]
    folds: tuple[str, ...]

    def __new__(cls, values: np.ndarray, folds: tuple[str, ...] = ()) -> Estimate:
        values = np.asarray(values, dtype=np.float64)
        if folds and len(folds) != values.size:
            raise ValueError(f"{len(folds)} fold names for {values.size} values")
        estimate = super().__new__(cls, float(values.mean()))
        estimate.n = int(values.size)
        estimate.half_width = interval_half_width(values)
        estimate.fold_values = tuple(float(v) for v in values)
        estimate.folds = tuple(folds)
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

    A fold's figure is the mean over its training seeds (Table 1's networks train with several:
    the seeds' spread is noise within a fold, not more folds, so the interval keeps n = folds).

    Attributes:
        key: the cell's key with ``fold="all"`` and ``seed="all"``.
        by_seed: fold -> seed -> its run (the paper split listed under its own fold).
    """

    key: CellKey
    by_seed: dict[str, dict[str, CellRun]] = field(repr=False)

    @property
    def by_fold(self) -> dict[str, CellRun]:
        """fold -> its representative run (the lowest seed's): figures and provenance read it."""
        return {fold: runs[min(runs, key=fold_order)] for fold, runs in self.by_seed.items()}

    @property
    def seeds(self) -> list[str]:
        """The training seeds every fold has, in order."""
        common = set.intersection(*(set(runs) for runs in self.by_seed.values())) if self.by_seed else set()
        return sorted(common, key=fold_order)

    @property
    def folds(self) -> list[str]:
        return sorted(self.by_fold, key=fold_order)

    @property
    def cv_folds(self) -> list[str]:
        """The folds that form the cross-validation, in order: the numbered folds, else the paper split alone."""
        numbered = [f for f in self.folds if f != "paper"]
        return numbered or self.folds

    @property
    def cv_runs(self) -> list[CellRun]:
        return [self.by_fold[f] for f in self.cv_folds]

    @property
    def figure_run(self) -> CellRun:
        """The cell's one representative run: the paper's split, else the highest fold."""
        paper = [self.by_fold[f] for f in self.folds if is_paper_split(self.by_fold[f])]
        return paper[0] if paper else self.by_fold[self.folds[-1]]

    def values(self, metric: str) -> dict[str, float]:
        """fold -> the metric's mean over that cross-validation fold's seeds, in fold order (folds
        where a seed lacks it left out)."""
        out = {}
        for fold in self.cv_folds:
            runs = [self.by_seed[fold][seed] for seed in self.seeds]
            if runs and all(metric in run.metrics for run in runs):
                out[fold] = float(np.mean([run.metrics[metric] for run in runs]))
        return out

    @property
    def metrics(self) -> dict[str, Estimate]:
        """metric -> its :class:`Estimate` over the cross-validation folds (only metrics every fold logged)."""
        names = {m for fold in self.cv_folds for run in self.by_seed[fold].values() for m in run.metrics}
        out = {}
        for name in sorted(names):
            values = self.values(name)
            if len(values) == len(self.cv_folds):
                out[name] = Estimate(np.array(list(values.values())), tuple(values))
        return out

    # What the tables' provenance columns read, as for one run.
    @property
    def params(self) -> dict[str, str]:
        return self.figure_run.params

    @property
    def run_id(self) -> str:
        return " ".join(self.by_seed[f][seed].run_id for f in self.cv_folds for seed in sorted(self.by_seed[f], key=fold_order))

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


def fold_order(fold: str) -> tuple[int, int]:
    """Sort key of fold names: the numbered folds in order, then ``paper``, then any other."""
    return (1, 0) if fold == "paper" else (0, int(fold)) if fold.isdigit() else (2, 0)


def fold_cells(cells: dict[CellKey, CellRun]) -> dict[CellKey, FoldedRun]:
    """Group the selected runs of one table by cell, across folds and seeds (keys get ``fold="all"``, ``seed="all"``)."""
    grouped: dict[CellKey, dict[str, dict[str, CellRun]]] = {}
    for key, run in cells.items():
        grouped.setdefault(replace(key, fold="all", seed="all"), {}).setdefault(key.fold, {})[key.seed] = run
    return {key: FoldedRun(key, by_seed) for key, by_seed in grouped.items()}


def figure_cells(folded: dict[CellKey, FoldedRun]) -> dict[CellKey, CellRun]:
    """One run per cell for the figures (:attr:`FoldedRun.figure_run`)."""
    return {key: cell.figure_run for key, cell in folded.items()}
