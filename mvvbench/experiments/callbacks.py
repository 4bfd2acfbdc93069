"""Hydra callback: the sweep's side of tracking, in the process that launches the jobs.

Before any job starts it creates the MLflow store and the study experiments (parallel workers
creating a fresh SQLite store at once fail), marks FAILED the parent runs of dead sweeps, and
holds the sweep's lock for as long as the sweep lives. Jobs create the parent run lazily (one per
table in the sweep, under a lock); at the end this callback ends them: FINISHED when all their
cells finished, FAILED otherwise. A sweep whose job raised never reaches ``on_multirun_end``
(Hydra re-raises first), so the same ending also runs at interpreter exit and on SIGTERM.
"""

from __future__ import annotations

import atexit
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from mvvbench.experiments import tracking
from mvvbench.experiments.cache import StageCache
from mvvbench.experiments.runner import sweep_key


class SweepTracking(Callback):
    """Registered in ``conf/run.yaml`` under ``hydra.callbacks``."""

    def __init__(self) -> None:
        self._open: tuple[str, list[str], str, Any] | None = None

    def __getstate__(self) -> dict[str, Any]:
        # Launchers pickle the callbacks into each job; the sweep's lock stays with the launcher.
        return {"_open": None}

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        tracking_uri = str(config.tracking_uri)
        cache = StageCache(config.cache_dir)
        experiment_ids = list(tracking.prepare_store(tracking_uri, cache.root / "locks").values())
        client = tracking.client_for(tracking_uri)
        for experiment_id in experiment_ids:
            tracking.fail_orphaned_runs(client, experiment_id, f"tags.`{tracking.TAG_ROLE}` = 'sweep'")
        sweep_dir = str(Path(config.hydra.sweep.dir).resolve())
        lock = cache.lock(f"sweep-{sweep_key(sweep_dir)}")
        lock.acquire()
        self._open = (tracking_uri, experiment_ids, sweep_dir, lock)
        tracking.raise_on_sigterm()
        atexit.register(self._finish, "the sweep ended before all its jobs returned")

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        atexit.unregister(self._finish)
        self._finish(None)

    def _finish(self, error: str | None) -> None:
        if self._open is None:
            return
        tracking_uri, experiment_ids, sweep_dir, lock = self._open
        self._open = None
        try:
            tracking.end_sweep_runs(tracking.client_for(tracking_uri), experiment_ids, sweep_dir, error=error)
        finally:
            lock.release()
