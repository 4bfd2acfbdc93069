"""Run one table cell: reuse a finished MLflow cell, else resolve its stages inside a child run.

A table module builds a :class:`Cell` (its row, its params and the stage graph ending in an
evaluation stage whose folder holds ``metrics.json`` and ``artifacts/``); :func:`run_cell`
does the rest the same way for every table: the cell's lock, reuse by ``mvvbench.cell_digest``,
the parent sweep run, params, config, datasets, metrics and artifacts (``docs/tracking.md``).

Importing it registers the resolver ``${mvvbench.unique:}`` of ``conf/run.yaml``'s run and sweep
folders: ``<pid>-<random hex>``, one value within one config (Hydra copies a sweep's resolver
cache into each job's config), so runs and sweeps started in the same second get folders of
their own; ``${mvvbench.keys:${node}}``, the keys of a config mapping as a sweep axis
(``conf/experiment/robustness.yaml`` sweeps its ``robustness.settings``); and
``${mvvbench.values:${node}}``, the items of a config list as one (``conf/experiment/learning_curve.yaml``
sweeps its ``learning_curve.strides``). Every process that
composes or runs ``run`` imports it (the task function's module, the sweep callback).
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import sys
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from mvvbench.base import tracking_store
from mvvbench.base.content_store import StageCache
from mvvbench.base.owner import Owner
from mvvbench.base.stages import Dataset, Pipeline, Stage, combined_digest
from mvvbench.base.threads import fixed_threads
from mvvbench.experiments import sweep_summary, tracking
from mvvbench.experiments.sweep_summary import OUTCOME_FILE

METRICS_FILE = "metrics.json"
ARTIFACTS_DIR = "artifacts"
MODEL_FILES = ("model.ckpt", "model.pkl")
# The sweep's launching process (``mvvbench.base.owner``), set by ``callbacks.SweepTracking``
# for the job processes it starts: it owns the sweep's parent run, which a job creates.
SWEEP_OWNER_VAR = "MVVBENCH_SWEEP_OWNER"


def unique_suffix() -> str:
    """``<pid>-<6 random hex digits>``: unique among the processes of a host, and across hosts."""
    return f"{os.getpid()}-{secrets.token_hex(3)}"


OmegaConf.register_new_resolver("mvvbench.unique", unique_suffix, use_cache=True, replace=True)


def mapping_keys(node: Mapping[str, Any]) -> str:
    """``a,b,c``: the keys of a config mapping, comma-separated, in order (a sweep over its entries)."""
    return ",".join(str(key) for key in node)


OmegaConf.register_new_resolver("mvvbench.keys", mapping_keys, replace=True)


def sequence_values(node: Sequence[Any]) -> str:
    """``8,4,2,1``: the items of a config list, comma-separated, in order (a sweep over them)."""
    return ",".join(str(value) for value in node)


OmegaConf.register_new_resolver("mvvbench.values", sequence_values, replace=True)


@dataclass(frozen=True)
class Cell:
    """One cell of a table.

    Attributes:
        table: ``table1`` | ``table2``.
        row: the table row label (``docs/tracking.md``).
        params: the contract's cell params (e.g. ``method``, ``fc``, ``dynthresh``).
        final: the evaluation stage; its folder holds ``metrics.json`` and ``artifacts/``.
        datasets: ``(dataset, context)`` pairs logged as run inputs (context ``train``/``test``).
        capture_path: the test capture (absolute), tag ``mvvbench.capture_path``.
    """

    table: str
    row: str
    params: Mapping[str, Any]
    final: Stage
    datasets: tuple[tuple[Dataset, str], ...]
    capture_path: Path

    @property
    def digest(self) -> str:
        return combined_digest(self.table, self.row, self.final.digest)

    @property
    def run_name(self) -> str:
        return " ".join([self.row, *(f"{k}={tracking.param_text(v)}" for k, v in self.params.items())])


@dataclass(frozen=True)
class CellResult:
    """What a cell gave: its MLflow run, its final metrics (by the evaluation's names, as in
    ``metrics.json``), and whether anything was computed."""

    run_id: str
    metrics: Mapping[str, float]
    reused: bool
    computed_stages: tuple[str, ...] = field(default=())


@dataclass(frozen=True)
class SweepContext:
    """Which sweep a cell belongs to: ``sweep_dir`` names it, ``single`` when the cell is alone;
    ``job_dir``: the job's own folder in a multirun, where it leaves its :data:`OUTCOME_FILE`."""

    sweep_dir: str
    single: bool
    job_dir: str | None = None

    @property
    def owner(self) -> Owner:
        """The process that ends the sweep's parent run: the launcher of a multirun, else this one."""
        launcher = None if self.single else Owner.parse(os.environ.get(SWEEP_OWNER_VAR, ""))
        return launcher or Owner.current()


def sweep_key(sweep_dir: str) -> str:
    return hashlib.sha256(sweep_dir.encode()).hexdigest()[:24]


def clean_up_after_dead_processes(client: Any, experiment_ids: Mapping[str, str], cache: StageCache) -> None:
    """What a killed process left: its RUNNING runs (marked FAILED) and its temporary stage folders
    (removed). Called when a sweep, or a cell run alone, starts; only provably dead owners count."""
    failed = tracking.fail_orphaned_runs(client, list(experiment_ids.values()))
    removed = cache.remove_abandoned()
    if failed or removed:
        print(
            f"[mvvbench] cleaned up after dead processes: {len(failed)} RUNNING run(s) marked FAILED, "
            f"{len(removed)} abandoned temporary folder(s) removed"
        )


def current_sweep() -> SweepContext:
    """The Hydra sweep this job belongs to, or a sweep of its own (single run, or no Hydra)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if HydraConfig.initialized():
        hydra_cfg = HydraConfig.get()
        if hydra_cfg.mode == RunMode.MULTIRUN:
            return SweepContext(
                str(Path(hydra_cfg.sweep.dir).resolve()), single=False, job_dir=str(Path(hydra_cfg.runtime.output_dir).resolve())
            )
        return SweepContext(str(Path(hydra_cfg.runtime.output_dir).resolve()), single=True)
    return SweepContext(f"direct-{uuid.uuid4().hex}", single=True)


def load_builder(node: DictConfig) -> Callable[[DictConfig, StageCache], Cell]:
    """The table's cell builder ``experiment.cell_builder`` names (``_target_``, a partial)."""
    from hydra.utils import instantiate

    return instantiate(node)


def resolved_container(cfg: DictConfig) -> dict[str, Any]:
    container = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(container, dict)
    container.pop("hydra", None)
    return container


def run_cell(cfg: DictConfig, *, sweep: SweepContext | None = None) -> CellResult:
    """Run (or reuse) the cell that ``cfg`` selects; see the module docstring."""
    if cfg.get("experiment") is None or not OmegaConf.select(cfg, "experiment.cell_builder._target_"):
        raise ValueError("no experiment selected: run `mvvbench run experiment=table1` (or table2)")
    sweep = sweep or current_sweep()
    cache = StageCache(cfg.cache_dir)
    tracking_uri = str(cfg.tracking_uri)
    experiment_ids = tracking_store.prepare_store(tracking_uri, cache.root / "locks")
    cell = load_builder(cfg.experiment.cell_builder)(cfg, cache)
    experiment_id = experiment_ids[cell.table]
    client = tracking_store.client_for(tracking_uri)
    profile = str(cfg.get("profile_name", "unknown"))
    key = sweep_key(sweep.sweep_dir)
    sweep_lock = cache.lock(f"sweep-{key}")
    if sweep.single:
        sweep_lock.acquire()
        clean_up_after_dead_processes(client, experiment_ids, cache)
    cell_lock = cache.lock(f"cell-{cell.digest}")
    cell_lock_path = str(Path(cell_lock.lock_file).resolve())
    error: BaseException | None = None
    try:
        with cell_lock:
            done = tracking.find_finished_cell(client, experiment_id, cell.digest)
            if done is not None:
                print(f"[mvvbench] {cell.table} {cell.run_name}: reusing finished run {done.info.run_id}")
                result = CellResult(done.info.run_id, tracking_store.evaluation_metrics(done.data.metrics), reused=True)
            else:
                tracking.fail_orphaned_runs(
                    client, [experiment_id], tags={tracking_store.TAG_CELL_DIGEST: cell.digest}, held_lock=cell_lock_path
                )
                with cache.lock(f"sweep-{key}-parent"):
                    parent = tracking.sweep_run(
                        client,
                        experiment_id,
                        table=cell.table,
                        sweep_dir=sweep.sweep_dir,
                        lock_path=str(Path(sweep_lock.lock_file).resolve()),
                        profile=profile,
                        owner=sweep.owner,
                    )
                result = _tracked(cfg, cell, cache, client, tracking_uri, experiment_id, parent, cell_lock_path)
                if sweep.single:
                    _log_single_cell_table(
                        client, experiment_ids, sweep, str(Path(sweep_lock.lock_file).resolve()), cell, profile, result.run_id
                    )
        _record_outcome(sweep, cell, profile, run_id=result.run_id, status="reused" if result.reused else "computed")
        return result
    except BaseException as raised:
        error = raised
        _record_outcome(sweep, cell, profile, run_id="", status="failed", error=tracking.error_text(raised))
        raise
    finally:
        if sweep.single:
            tracking.end_sweep_runs(client, [experiment_id], sweep.sweep_dir, error=None if error is None else repr(error))
            sweep_lock.release()


def _log_single_cell_table(
    client: Any,
    experiment_ids: Mapping[str, str],
    sweep: SweepContext,
    lock_path: str,
    cell: Cell,
    profile: str,
    run_id: str,
) -> None:
    """A cell run alone has a parent run too: give it the one-cell table, as a sweep's parent has."""
    outcome = sweep_summary.Outcome(sweep.sweep_dir, "computed", cell.table, cell.row, cell.run_name, run_id, profile)
    try:
        sweep_summary.log_sweep_tables(client, experiment_ids, sweep.sweep_dir, lock_path, (outcome,), sweep.owner)
    except Exception as failure:  # the table is a view of the cell: it never fails the cell
        print(f"[mvvbench] the cell's table was not logged on its parent run: {tracking.error_text(failure)}", file=sys.stderr)


def _record_outcome(sweep: SweepContext, cell: Cell, profile: str, *, run_id: str, status: str, error: str = "") -> None:
    """Leave the job's :data:`OUTCOME_FILE` (multirun jobs only)."""
    if sweep.job_dir is None:
        return
    record = {
        "table": cell.table,
        "row": cell.row,
        "run_name": cell.run_name,
        "run_id": run_id,
        "status": status,
        "profile": profile,
        "error": error,
    }
    path = Path(sweep.job_dir) / OUTCOME_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2))


def _tracked(
    cfg: DictConfig,
    cell: Cell,
    cache: StageCache,
    client: Any,
    tracking_uri: str,
    experiment_id: str,
    parent_run_id: str,
    lock_path: str,
) -> CellResult:
    tags = {
        tracking_store.TAG_TABLE: cell.table,
        tracking_store.TAG_ROW: cell.row,
        tracking_store.TAG_CELL_DIGEST: cell.digest,
        tracking_store.TAG_PROFILE: str(cfg.get("profile_name", "unknown")),
        tracking_store.TAG_CAPTURE: str(Path(cell.capture_path).resolve()),
    }
    print(f"[mvvbench] {cell.table} {cell.run_name}: running (cell {cell.digest[:12]})")
    with tracking.cell_run(
        client,
        tracking_uri,
        experiment_id,
        run_name=cell.run_name,
        parent_run_id=parent_run_id,
        tags=tags,
        lock_path=lock_path,
    ) as run:
        container = resolved_container(cfg)
        run.log_params(
            tracking.cell_params(container, table=cell.table, row=cell.row, profile=tags[tracking_store.TAG_PROFILE], params=cell.params)
        )
        run.log_text(OmegaConf.to_yaml(OmegaConf.create(container)), "config.yaml")
        for dataset, context in cell.datasets:
            run.log_dataset(name=dataset.name, digest=dataset.digest, source=str(dataset.path), context=context)
        pipeline = Pipeline(cache, logger=run.lightning_logger)
        with fixed_threads(int(cfg.train.threads)):
            final = pipeline.path(cell.final)
        metrics = json.loads((final / METRICS_FILE).read_text())
        run.log_metrics(tracking_store.tracked_metrics(metrics))
        run.log_metrics(volume_fidelity_metrics(pipeline) | training_metrics(pipeline))
        run.set_tags(
            {
                f"mvvbench.stage.{r.stage}": ("computed" if r.computed else "reused") + f":{r.digest[:12]}"
                for r in pipeline.resolutions
                if r.stored
            }
        )
        artifacts = final / ARTIFACTS_DIR
        for path in sorted(artifacts.iterdir()) if artifacts.is_dir() else []:
            run.log_artifact(path)
        for resolution in pipeline.resolutions:
            model = next((resolution.path / m for m in MODEL_FILES if (resolution.path / m).is_file()), None)
            if model is not None and (resolution.computed or not resolution.trains):
                run.log_artifact(model, f"model/{resolution.stage}")
    return CellResult(run.run_id, metrics, reused=False, computed_stages=tuple(pipeline.computed_stages()))


def volume_fidelity_metrics(pipeline: Pipeline) -> dict[str, float]:
    """``volume/<capture stem>/<figure>``: the PVH fidelity of every capture the cell's features
    came from (``mvvbench.volume.fidelity``; synthetic captures only)."""
    metrics = {}
    for resolution in pipeline.resolutions:
        meta_path = resolution.path / "meta.json"
        if resolution.stage != "features" or not meta_path.is_file():
            continue
        meta = json.loads(meta_path.read_text())
        stem = Path(meta.get("capture_path", "capture")).stem
        metrics |= {f"volume/{stem}/{name}": float(value) for name, value in meta.get("fidelity", {}).items()}
    return metrics


def training_metrics(pipeline: Pipeline) -> dict[str, float]:
    """``<stage>/final_<figure>``: the final training figures of every network the cell used
    (``training_summary.json`` beside its weights; trained here or reused from the store)."""
    metrics = {}
    for resolution in pipeline.resolutions:
        summary = resolution.path / "training_summary.json"
        if resolution.trains and summary.is_file():
            figures = json.loads(summary.read_text())
            metrics |= {f"{resolution.stage}/final_{k}": float(v) for k, v in figures.items() if isinstance(v, int | float)}
    return metrics
