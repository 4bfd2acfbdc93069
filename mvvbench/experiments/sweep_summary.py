"""The end of a sweep: its table on the parent run, and the summary printed to the console.

Each multirun job leaves an outcome record in its folder (:data:`OUTCOME_FILE`, written by ``runner``): the cell's
table and row, its MLflow run, and whether the cell was computed, reused from an earlier run, or
failed. A job folder without one (the job died, or failed before its cell was built) counts as
failed. From those records the launching process (``callbacks.SweepTracking``) logs on each
table's parent run the table those cells make (``report.tables``: the same grids as
``mvvbench report``, over this sweep's cells only) as an MLflow table (``<table>.json``, which
the UI shows under Artifacts), Markdown and CSV, and summary metrics: each table cell's headline
figures as the mean over its folds (``<metric>/<cell label>``) and ``sweep/cells_*`` counts.
"""

from __future__ import annotations

import json
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mvvbench.base import tracking_store
from mvvbench.evaluation.metric_names import tracked_name

# A multirun job's record of its cell (table, row, run, computed | reused | failed); JSON in the
# job's Hydra output folder.
OUTCOME_FILE = "mvvbench_cell.json"
# The figures a table cell is summarised by on the parent run (the table's headline columns).
HEADLINE_METRICS: dict[str, tuple[str, ...]] = {
    "table1": ("map_pct",),
    "robustness": ("map_pct",),
    "table2": ("position_error_mm", "angle_error_deg"),
    "learning_curve": ("position_error_mm",),
}
STATUSES = ("computed", "reused", "failed")
_UNSAFE_NAME = re.compile(r"[^\w.\- /]+")  # what MLflow refuses in a metric name (e.g. "+")


@dataclass(frozen=True)
class Outcome:
    """One job's cell: ``status`` computed | reused | failed; ``run_id`` empty for a failure."""

    job_dir: str
    status: str
    table: str = ""
    row: str = ""
    run_name: str = ""
    run_id: str = ""
    profile: str = ""
    error: str = ""


@dataclass(frozen=True)
class SweepOutcomes:
    """The outcomes of a sweep's jobs, and per table the parent run its table went to."""

    outcomes: tuple[Outcome, ...]
    parents: dict[str, str] = field(default_factory=dict)  # table -> parent run id

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)

    @property
    def tables(self) -> list[str]:
        return sorted({o.table for o in self.outcomes if o.table})


def read_outcomes(sweep_dir: str | Path) -> tuple[Outcome, ...]:
    """The outcome of every job folder under ``sweep_dir`` (one holding Hydra's ``.hydra`` or a record)."""
    root = Path(sweep_dir)
    job_dirs = {path.parent for path in [*root.rglob(".hydra"), *root.rglob(OUTCOME_FILE)]}
    outcomes = []
    for job_dir in sorted(job_dirs):
        record = job_dir / OUTCOME_FILE
        if not record.is_file():
            outcomes.append(
                Outcome(str(job_dir), "failed", error="the job left no outcome record (it died or failed before its cell was built)")
            )
            continue
        fields = json.loads(record.read_text())
        outcomes.append(Outcome(str(job_dir), **{k: str(v) for k, v in fields.items() if k in _OUTCOME_FIELDS}))
    return tuple(outcomes)


_OUTCOME_FIELDS = frozenset(Outcome.__dataclass_fields__) - {"job_dir"}


def metric_label(text: str) -> str:
    """``text`` as a piece of an MLflow metric name (``4K CNN1+DA2`` -> ``4K CNN1_DA2``)."""
    return _UNSAFE_NAME.sub("_", text).strip()


def _cell_label(table: str, key: Any) -> str:
    from mvvbench.report.tables import fc_label, table1_row_label

    if table == "table1":
        return table1_row_label(key.row, key.fc)
    if table == "robustness":
        return f"{table1_row_label(key.row, key.fc)} {key.setting}"
    state = "on" if key.dynthresh else "off"
    label = f"{key.row} FC {fc_label(key.fc)} DynThrs {state}"
    return f"{label} stride {key.setting}" if table == "learning_curve" else label


def _rows_with_results(grid: Any) -> Any:
    """``grid`` less the rows where none of its own figures is tracked (cells the sweep did not run;
    the paper's published column does not count)."""
    from mvvbench.report.tables import Marker

    measured = [i for i, c in enumerate(grid.columns) if c.number_format and not c.name.startswith("paper_")]
    grid.rows = [row for row in grid.rows if any(not isinstance(row[i], Marker) for i in measured)]
    return grid


def sweep_table(runs: list[Any], sweep: Any = None) -> tuple[str, str, dict[str, list[Any]], dict[str, float]]:
    """The table a sweep's FINISHED cell runs (MLflow ``Run`` objects, one table) make.

    Returns (Markdown, CSV, the table as columns for ``MlflowClient.log_table``, summary metrics).
    Markdown holds the table's grids as ``mvvbench report`` draws them (Table 1 and the
    information ladder, Table 2 and its further metrics, the robustness study's grids, or the learning
    curve's table) for the cells the sweep ran; CSV and the MLflow table its flat records (one per cell,
    fold means at full precision, ``n/a`` where a figure does not apply). ``sweep``: the
    ``report.store.SweepRun`` the cells are shown under.
    """
    from mvvbench.report import formats, learning_curve, robustness, tables
    from mvvbench.report.folds import fold_cells
    from mvvbench.report.store import cell_run
    from mvvbench.report.write import default_settings

    sweeps = {sweep.run_id: sweep} if sweep is not None else {}
    chosen: dict[Any, Any] = {}
    for cell in (cell_run(run, sweeps) for run in runs):
        best = chosen.get(cell.key)
        if best is None or (cell.end_ms, cell.run_id) > (best.end_ms, best.run_id):
            chosen[cell.key] = cell
    table = next(iter(chosen)).table if chosen else ""
    folded = fold_cells(chosen)
    number_formats = dict(default_settings().number_formats)
    if table == "table1":
        grids = [tables.build_table1(folded, number_formats)]
        if any(key.row in tables.LADDER_ROWS and key.row not in tables.TABLE1_ROWS for key in folded):
            grids.append(tables.build_ladder(folded, number_formats))
        records = tables.table1_records(folded)
    elif table == robustness.TABLE:
        grids = [robustness.build_grid(folded, number_formats, metric) for metric in robustness.METRICS]
        grids.append(robustness.build_differences(folded, number_formats))
        records = robustness.records(folded)
    elif table == learning_curve.TABLE:
        grids = [learning_curve.build_table(folded, number_formats)]
        records = learning_curve.records(folded)
    else:
        grids = [tables.build_table2(folded, number_formats), tables.build_table2_extras(folded, number_formats)]
        records = tables.table2_records(folded)
    markdown = "\n".join(formats.to_markdown(_rows_with_results(grid), label="") for grid in grids)
    records = [record for record in records if record["status"] != "missing"]
    columns: dict[str, list[Any]] = {name: [] for name in (records[0] if records else {})}
    for record in records:
        for name, value in record.items():
            columns[name].append(_json_value(value))
    summary = {}
    for key, cell in folded.items():
        label = metric_label(_cell_label(table, key))
        for metric in HEADLINE_METRICS.get(table, ()):
            if metric in cell.metrics:
                summary[f"{tracked_name(metric)}/{label}"] = float(cell.metrics[metric])
    return markdown, formats.to_csv(records), columns, summary


def _json_value(value: Any) -> Any:
    from mvvbench.report.tables import MISSING, NOT_APPLICABLE

    if value is MISSING:
        return None
    if value is NOT_APPLICABLE:
        return "n/a"
    return float(value) if isinstance(value, float) else value


def log_sweep_tables(client: Any, outcomes: tuple[Outcome, ...], parent_of: Callable[[str, str], str]) -> SweepOutcomes:
    """Log each table's part of the sweep on its parent run: ``parent_of(table, profile)``, the run id
    (the launcher's ``tracking.sweep_run``, which creates it when every cell was reused)."""
    from mlflow.entities import Metric

    from mvvbench.report.errors import ReportError
    from mvvbench.report.store import SweepRun

    parents = {}
    for table in sorted({o.table for o in outcomes if o.table}):
        mine = [o for o in outcomes if o.table == table]
        profile = next((o.profile for o in mine if o.profile), "unknown")
        parent = parent_of(table, profile)
        parents[table] = parent
        finished = [client.get_run(o.run_id) for o in mine if o.status != "failed" and o.run_id]
        metrics = {f"sweep/cells_{status}": float(sum(o.status == status for o in mine)) for status in STATUSES}
        if finished:
            info = client.get_run(parent).info
            sweep = SweepRun(parent, info.run_name or parent, table, int(info.start_time or 0))
            try:
                markdown, csv_text, columns, summary = sweep_table(finished, sweep)
            except ReportError as refused:  # cells the report cannot read (docs/tracking.md): no table, counts still
                print(f"[mvvbench] {table}: the sweep's table was not logged: {refused}", file=sys.stderr)
            else:
                client.log_text(parent, markdown, f"{table}.md")
                client.log_text(parent, csv_text, f"{table}.csv")
                client.log_table(parent, data=columns, artifact_file=f"{table}.json")
                metrics |= summary
        reused = [o.run_id for o in mine if o.status == "reused"]
        if reused:  # the cells this sweep took from earlier sweeps (they are no children of this run)
            client.log_text(parent, "\n".join(reused) + "\n", "reused_cell_runs.txt")
        client.log_param(parent, "table", table)
        client.log_param(parent, "profile", profile)
        now = int(time.time() * 1000)
        items = [Metric(name, value, now, 0) for name, value in metrics.items()]
        for start in range(0, len(items), 500):
            client.log_batch(parent, metrics=items[start : start + 500], synchronous=True)
    return SweepOutcomes(outcomes, parents)


def summary_lines(result: SweepOutcomes, tracking_uri: str) -> list[str]:
    """What the console says when a sweep ends: counts, where the runs went, the next command."""
    counts = ", ".join(f"{result.count(status)} {status}" for status in STATUSES)
    lines = [f"[mvvbench] sweep done: {len(result.outcomes)} cells: {counts}"]
    for outcome in result.outcomes:
        if outcome.status == "failed":
            what = f"{outcome.table} {outcome.run_name}" if outcome.table else outcome.job_dir
            lines.append(f"[mvvbench]   failed: {what}: {outcome.error or 'see the job log'}")
    names = ", ".join(
        tracking_store.EXPERIMENTS[t] + (f" (parent run {result.parents[t]})" if t in result.parents else "") for t in result.tables
    )
    lines.append(f"[mvvbench] tracking: {tracking_uri}; experiment: {names or 'none'}")
    lines.append(f"[mvvbench] next: mvvbench report {tracking_uri}  (tables and figures under reports/)")
    return lines
