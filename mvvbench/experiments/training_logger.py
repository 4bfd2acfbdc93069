"""The Lightning logger of a cell's training stages: curves into the cell's MLflow run, nothing else.

Lightning's ``MLFlowLogger`` logs under the names the modules and the trainer use (``epoch``, a
module's ``train/loss``), logs the module's hyperparameters as params, and on a successful fit
ends the run FINISHED. A cell's run logs only the params that describe it, keeps training curves
under ``train/`` (``tracking_store.training_metric_name``) so its result metrics compare cleanly, and
ends only when the whole cell has (``tracking.cell_run``): a worker that dies after training but
before its evaluation must leave the run RUNNING, never FINISHED without results.
"""

from __future__ import annotations

from argparse import Namespace
from collections.abc import Mapping
from typing import Any

from lightning.pytorch.loggers import MLFlowLogger
from typing_extensions import override

from mvvbench.base.tracking_store import training_metric_name


class TrainingCurveLogger(MLFlowLogger):
    """``MLFlowLogger`` writing metrics under ``train/``, no hyperparameters, and leaving the run open."""

    @override
    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        super().log_metrics({training_metric_name(name): value for name, value in metrics.items()}, step)

    @override
    def log_hyperparams(self, params: dict[str, Any] | Namespace) -> None:
        """Not logged: the cell's params are ``tracking.cell_params``; its ``config.yaml`` has the rest."""

    @override
    def finalize(self, status: str = "success") -> None:
        """Leave the run's status to the cell (the parent class would end it here)."""
