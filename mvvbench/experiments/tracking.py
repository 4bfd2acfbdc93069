"""The MLflow writer: a parent run per sweep, a child run per table cell.

What a run logs is the contract in ``docs/tracking.md``; this module is the only writer. Every
call names the tracking URI explicitly (Lightning's ``MLFlowLogger`` would otherwise fall back to
``file:./mlruns``). A cell run ends FINISHED only when the cell returned; any exception, a
``KeyboardInterrupt`` or a SIGTERM (turned into an exception by :func:`raise_on_sigterm`) ends
it FAILED with the error in the tag ``mvvbench.error``. A worker killed outright (SIGKILL)
cannot end its run: every run records its owning process (tag ``mvvbench.owner``, host, pid and
start time), and the next sweep to start marks FAILED every RUNNING run whose owner is gone
(:func:`fail_orphaned_runs`), as does the next worker that takes the cell's lock.

The store's names, client, searches and preparation are ``mvvbench.base.tracking_store``'s.
"""

from __future__ import annotations

import os
import signal
import socket
import time
import traceback
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from filelock import FileLock, Timeout

from mvvbench.base.owner import Owner
from mvvbench.base.tracking_store import (
    TAG_CELL_DIGEST,
    TAG_ERROR,
    TAG_GIT,
    TAG_HOST,
    TAG_LOCK,
    TAG_OWNER,
    TAG_PARENT,
    TAG_PROFILE,
    TAG_ROLE,
    TAG_ROW,
    TAG_SWEEP_DIR,
    TAG_TABLE,
    TAG_VERSIONS,
    git_commit,
    library_versions,
    search_runs,
)

if TYPE_CHECKING:
    from mlflow import MlflowClient
    from mlflow.entities import Run

_MAX_PARAM_CHARS = 6000
_MAX_ERROR_CHARS = 5000


def _method_option_nodes(table: str, params: Mapping[str, Any]) -> tuple[str, ...]:
    """The config nodes holding the options of the method a cell runs (its estimator, not the
    front end or the study settings every cell shares; those are in its ``config.yaml``)."""
    if table in ("table2", "learning_curve"):  # the learning curve's cells are Table 2's fitted to fewer frames
        method = str(params.get("method", ""))
        if method == "REG":
            return ("regression_model", "augment")  # CNN2 and the augmentation it trains with
        return (f"embedding.{method.lower()}",) if method in ("NN", "PLE", "GP", "GPLVM") else ()
    if table in ("table1", "robustness"):  # the robustness study's cells are Table 1's on other captures
        nodes = ("model", "augment") if str(params.get("descriptor", "")) == "CNN1" else ()
        return nodes + (("classifier",) if str(params.get("classifier", "")) == "SVM" else ())
    return ()


def _node(config: Mapping[str, Any], dotted: str) -> Mapping[str, Any] | None:
    node: Any = config
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, Mapping) else None
    return node if isinstance(node, Mapping) else None


# Leaves of an option node that name or describe it rather than set it.
_LABEL_LEAVES = frozenset({"name", "description", "method", "_target_"})


def cell_params(config: Mapping[str, Any], *, table: str, row: str, profile: str, params: Mapping[str, Any]) -> dict[str, str]:
    """The params that describe a cell, from its resolved config (``docs/tracking.md``).

    ``table``, ``row``, ``profile``, the table module's cell params (``params``: method or
    descriptor/augment/classifier, ``fc``, ``dynthresh``, ``fold``, ``paper_split``; ``dynthresh``
    is added from ``representation.dynthresh.enabled`` where the table leaves it out), and the
    options of the cell's own method under their config names (``embedding.gp.pca_dims``),
    flattened. Left out: other methods' options, labels (``name``, ``description``), options set
    to null (absent = not set), and any option equal to a cell param of the same leaf name
    (``model.fc`` beside ``fc``). Values are text (booleans ``true``/``false``).
    """
    described = {"table": table, "row": row, "profile": profile, **params}
    dynthresh = _node(config, "representation.dynthresh")
    if "dynthresh" not in described and dynthresh is not None and "enabled" in dynthresh:
        described["dynthresh"] = bool(dynthresh["enabled"])
    out = {key: param_text(value) for key, value in described.items()}
    for dotted in _method_option_nodes(table, params):
        node = _node(config, dotted)
        for key, value in flatten_values(node or {}, f"{dotted}.").items():
            leaf = key.rsplit(".", 1)[-1]
            if value is None or leaf in _LABEL_LEAVES or (leaf in out and out[leaf] == param_text(value)):
                continue
            out[key] = param_text(value)
    return out


def param_text(value: Any) -> str:
    """A param's text: booleans ``true``/``false`` (as YAML writes them), others ``str``, cut to MLflow's limit."""
    text = ("true" if value else "false") if isinstance(value, bool) else str(value)
    return text[:_MAX_PARAM_CHARS]


def flatten_values(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (values kept as they are)."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, Mapping):
            flat.update(flatten_values(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def raise_on_sigterm() -> None:
    """Make SIGTERM raise ``KeyboardInterrupt`` in the main thread, so runs end FAILED, not RUNNING."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    owner = os.getpid()

    def _handler(signum: int, _frame: Any) -> None:
        if os.getpid() != owner:
            # A forked worker (e.g. the features pool) inherits this handler; it holds no run
            # of its own, so it just ends as SIGTERM would end it.
            os._exit(128 + signum)
        raise KeyboardInterrupt(f"signal {signum} (SIGTERM)")

    signal.signal(signal.SIGTERM, _handler)


def error_text(error: BaseException) -> str:
    """The exception's one-line text (type and message), cut to MLflow's tag limit."""
    text = "".join(traceback.format_exception_only(type(error), error)).strip()
    return text[:_MAX_ERROR_CHARS] or type(error).__name__


def _lock_is_free(lock_path: str, host: str) -> bool:
    """True when the lock a RUNNING run recorded is not held (its process is gone)."""
    if host != socket.gethostname() or not Path(lock_path).is_file():
        return False
    try:
        with FileLock(lock_path, timeout=0):
            return True
    except Timeout:
        return False


def fail_run(client: MlflowClient, run_id: str, error: str) -> None:
    client.set_tag(run_id, TAG_ERROR, error[:_MAX_ERROR_CHARS])
    client.set_terminated(run_id, status="FAILED")


def owner_is_gone(tags: Mapping[str, str]) -> bool:
    """Whether the process that owns a run (its ``mvvbench.owner`` tag) has provably ended; a run
    from before the tag counts as orphaned when the lock it recorded is free."""
    owner = Owner.parse(tags.get(TAG_OWNER, ""))
    if owner is not None:
        return owner.is_gone()
    return _lock_is_free(tags.get(TAG_LOCK, ""), tags.get(TAG_HOST, ""))


def fail_orphaned_runs(
    client: MlflowClient,
    experiment_ids: list[str],
    *,
    tags: Mapping[str, str] | None = None,
    held_lock: str | None = None,
) -> list[str]:
    """Mark FAILED the RUNNING runs (with ``tags``, if given) whose owner process is gone.

    ``held_lock``: a lock path the caller holds; a run recorded with it cannot have a live owner.
    Returns the run ids marked.
    """
    orphaned = []
    for run in search_runs(client, experiment_ids, tags=tags, status="RUNNING"):
        recorded = run.data.tags
        if TAG_ROLE not in recorded:  # not a run of the studies (e.g. one a user opened by hand)
            continue
        owned_by_us = held_lock is not None and recorded.get(TAG_LOCK) == held_lock and recorded.get(TAG_HOST) == socket.gethostname()
        if owned_by_us or owner_is_gone(recorded):
            owner = recorded.get(TAG_OWNER) or f"lock {recorded.get(TAG_LOCK, '')}"
            fail_run(
                client,
                run.info.run_id,
                f"worker died before ending this run (its process {owner} is gone; found RUNNING by {Owner.current()})",
            )
            orphaned.append(run.info.run_id)
    return orphaned


def find_finished_cell(client: MlflowClient, experiment_id: str, cell_digest: str) -> Run | None:
    """The newest FINISHED cell run with this ``mvvbench.cell_digest``, or None."""
    runs = search_runs(
        client,
        [experiment_id],
        tags={TAG_CELL_DIGEST: cell_digest, TAG_ROLE: "cell"},
        status="FINISHED",
        order_by=["attributes.start_time DESC"],
        max_results=1,
    )
    return runs[0] if runs else None


def sweep_run(
    client: MlflowClient,
    experiment_id: str,
    *,
    table: str,
    sweep_dir: str,
    lock_path: str,
    profile: str,
    owner: Owner,
) -> str:
    """The RUNNING parent run of the sweep in ``sweep_dir`` for ``table``, created if missing.

    Jobs of one sweep share it; the caller holds a lock so only one job creates it. ``owner``: the
    process that ends it (the sweep's launching process, or the cell's own when run alone).
    """
    runs = search_runs(client, [experiment_id], tags={TAG_ROLE: "sweep", TAG_SWEEP_DIR: sweep_dir}, status="RUNNING", max_results=1)
    if runs:
        return runs[0].info.run_id
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    run = client.create_run(
        experiment_id,
        run_name=f"{table}-sweep-{stamp}",
        tags={
            TAG_ROLE: "sweep",
            TAG_TABLE: table,
            TAG_SWEEP_DIR: sweep_dir,
            TAG_LOCK: lock_path,
            TAG_HOST: owner.host,
            TAG_OWNER: str(owner),
            TAG_PROFILE: profile,
            TAG_GIT: git_commit(),
        },
    )
    return run.info.run_id


def end_sweep_runs(client: MlflowClient, experiment_ids: list[str], sweep_dir: str, *, error: str | None) -> None:
    """End the sweep's parent runs: FINISHED when every child finished, else FAILED naming them.

    A child still RUNNING whose process is gone (a job the launcher's end killed) is marked FAILED first.
    """
    for run in search_runs(client, experiment_ids, tags={TAG_ROLE: "sweep", TAG_SWEEP_DIR: sweep_dir}, status="RUNNING"):
        fail_orphaned_runs(client, [run.info.experiment_id], tags={TAG_PARENT: run.info.run_id})
        children = search_runs(client, [run.info.experiment_id], tags={TAG_PARENT: run.info.run_id})
        failed = [c.data.tags.get(TAG_ROW, c.info.run_id) for c in children if c.info.status != "FINISHED"]
        if error is None and not failed:
            client.set_terminated(run.info.run_id, status="FINISHED")
        else:
            reason = error or f"{len(failed)} cell(s) did not finish: {', '.join(failed)}"
            fail_run(client, run.info.run_id, reason)


@dataclass
class CellRun:
    """An open child run; every method logs to it through an explicit client."""

    client: MlflowClient
    tracking_uri: str
    experiment_name: str
    run_id: str

    def log_params(self, params: Mapping[str, Any]) -> None:
        from mlflow.entities import Param

        items = [Param(k, str(v)[:_MAX_PARAM_CHARS]) for k, v in params.items()]
        for start in range(0, len(items), 100):
            self.client.log_batch(self.run_id, params=items[start : start + 100], synchronous=True)

    def log_metrics(self, metrics: Mapping[str, float], *, step: int = 0) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        items = [Metric(k, float(v), now, step) for k, v in metrics.items()]
        for start in range(0, len(items), 500):
            self.client.log_batch(self.run_id, metrics=items[start : start + 500], synchronous=True)

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        for key, value in tags.items():
            self.client.set_tag(self.run_id, key, str(value))

    def log_artifact(self, path: str | os.PathLike[str], artifact_path: str | None = None) -> None:
        self.client.log_artifact(self.run_id, str(path), artifact_path)

    def log_text(self, text: str, artifact_file: str) -> None:
        self.client.log_text(self.run_id, text, artifact_file)

    def log_dataset(self, *, name: str, digest: str, source: str, context: str) -> None:
        """A dataset input (``mlflow.log_input``'s record): name, digest, source path, context."""
        import warnings

        from mlflow.data.dataset_source_registry import resolve_dataset_source
        from mlflow.data.meta_dataset import MetaDataset
        from mlflow.entities import DatasetInput, InputTag

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            dataset = MetaDataset(source=resolve_dataset_source(source), name=name, digest=digest[:36])
        entity = DatasetInput(dataset._to_mlflow_entity(), tags=[InputTag("mlflow.data.context", context)])
        self.client.log_inputs(self.run_id, datasets=[entity])

    def lightning_logger(self) -> Any:
        """A Lightning logger writing the training curves into this run under ``train/``
        (:class:`~mvvbench.experiments.training_logger.TrainingCurveLogger`)."""
        from mvvbench.experiments.training_logger import TrainingCurveLogger

        return TrainingCurveLogger(
            experiment_name=self.experiment_name,
            run_id=self.run_id,
            tracking_uri=self.tracking_uri,
            log_model=False,
        )


@contextmanager
def cell_run(
    client: MlflowClient,
    tracking_uri: str,
    experiment_id: str,
    *,
    run_name: str,
    parent_run_id: str,
    tags: Mapping[str, str],
    lock_path: str,
) -> Iterator[CellRun]:
    """Open a child run of ``parent_run_id``; FINISHED on return, FAILED (with the error) on any raise."""
    os.environ.pop("MLFLOW_RUN_ID", None)  # it would override the parent we name explicitly
    experiment = client.get_experiment(experiment_id)
    run = client.create_run(
        experiment_id,
        run_name=run_name,
        tags={
            **tags,
            TAG_ROLE: "cell",
            TAG_PARENT: parent_run_id,
            TAG_GIT: git_commit(),
            TAG_VERSIONS: library_versions(),
            TAG_LOCK: lock_path,
            TAG_HOST: socket.gethostname(),
            TAG_OWNER: str(Owner.current()),
        },
    )
    cell = CellRun(client, tracking_uri, experiment.name, run.info.run_id)
    try:
        yield cell
    except BaseException as error:
        fail_run(client, cell.run_id, error_text(error))
        raise
    client.set_terminated(cell.run_id, status="FINISHED")
