"""The learning curve: Table 2's NN and REG cells fitted to fewer Ballet training frames.

A cell is the Table 2 cell (``table2.build_cell``) of ``table2_method`` (the experiment's sweep runs nn
and reg; any other row fits the same way) on one fold of the profile's ``experiment.ballet_folds``, at the widest FC width (``model.fc``'s
default) with dynamic thresholding on (``conf/experiment/learning_curve.yaml``), whose estimator is fitted
to every ``experiment.ballet_train_stride``-th training frame (``ballet_split.split_frames``; the sweep
runs ``learning_curve.strides``). It is filed under the table ``learning_curve`` (its own MLflow
experiment, so Table 2's report, findings and figures never select it), with params ``train_stride``,
``setting`` (``1/<stride>``, the share of training frames kept) and ``train_frames`` (how many the
estimator is fitted to). A stride-1 cell resolves the very stages of Table 2's cell of its method and
fold (the stage store shares them), and no cell registers an estimator (``tracking.log_models: none``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from omegaconf import DictConfig

from mvvbench.base.content_store import StageCache
from mvvbench.base.stages import Dataset
from mvvbench.experiments import table2
from mvvbench.experiments.runner import Cell

TABLE = "learning_curve"


def setting_name(stride: int) -> str:
    """``1/<stride>``: the share of the training frames a cell of ``stride`` keeps."""
    return f"1/{stride}"


def training_frames(training_captures: Sequence[Dataset], stride: int) -> int:
    """How many frames a cell's estimator is fitted to: every ``stride``-th frame of the training
    sequences' captures (``split_frames`` keeps frames 0, stride, 2 * stride, ... of them), ceil(frames / stride)."""
    from mvvbench.capture.reader import open_capture

    if stride < 1:
        raise ValueError(f"experiment.ballet_train_stride must be >= 1, got {stride}")
    total = 0
    for dataset in training_captures:
        with open_capture(dataset.path) as capture:
            total += capture.frame_count
    return -(-total // stride)


def build_cell(cfg: DictConfig, cache: StageCache) -> Cell:
    """The Table 2 cell ``cfg`` selects (the sweep's NN and REG, or any other row), fitted to every ``experiment.ballet_train_stride``-th
    training frame, filed under the table ``learning_curve``."""
    log_models = str(cfg.tracking.log_models)
    if log_models != "none":
        raise ValueError(
            f"tracking.log_models={log_models}: the learning curve registers no estimator (it would be registered "
            "under Table 2's model name, fitted to fewer frames); leave it at none (conf/experiment/learning_curve.yaml)"
        )
    stride = int(cfg.experiment.ballet_train_stride)
    cell = table2.build_cell(cfg, cache)
    ballet_training = [dataset for dataset, context in cell.datasets if context == "train"]
    params = {
        **cell.params,
        "train_stride": stride,
        "setting": setting_name(stride),
        "train_frames": training_frames(ballet_training, stride),
    }
    return dataclasses.replace(cell, table=TABLE, params=params)
