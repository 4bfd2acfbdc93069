"""Training entry points: ``fit_cnn1`` and ``fit_cnn2``, seeded, checkpointed, resumable.

``cfg`` is a mapping (DictConfig or dict) with three sections, as composed from
``conf/model/*.yaml``, ``conf/augment/*.yaml`` and the profile's ``train:`` section:

- ``model``: ``network`` (the descriptor network: ``{_target_: CLASS, <its arguments>}``, see
  ``mvvbench.models.network``; conf/model/ names ``mvvbench.models.trunk.AlexNetTrunk``), ``fc``
  (the width of its descriptor layers), and for CNN1 ``num_classes`` and ``descriptor_layer``;
- ``augment``: ``name`` (none | da1 | da2), ``noise_std``, ``blur_sigma_min_deg``,
  ``blur_sigma_max_deg``;
- ``train``: ``seed``, ``epochs``, ``cnn2_epochs`` (optional: CNN2's epochs when they differ
  from CNN1's), ``batch_size``, ``cnn2_batch_size`` (optional, likewise), ``optimizer``, ``lr``, ``momentum``, ``weight_decay``,
  ``scheduler``, ``warmup_epochs`` (default 0), ``accelerator``, ``devices``, ``strategy``,
  ``precision``, ``deterministic``, ``threads`` (torch and BLAS threads of the whole fit, and of
  each DDP rank: ``mvvbench.base.threads``), ``num_workers``, ``stats_frames``, ``enable_progress_bar``, ``checkpoint_every_epochs``.

``devices: N`` with ``strategy: ddp`` trains data-parallel (DDP) in N processes spawned from this
one (gloo on CPUs, NCCL on GPUs), each on ``batch_size / N`` frames a step, so the optimisation
sees the same global batch as one process. Spawned, not re-launched: Lightning's default DDP
launcher would run the whole calling script (a sweep cell, a test session) again per rank. The
ranks train and rank 0 writes the checkpoints and logs the curves; this process receives the
final weights and does the rest (summary, MLflow's final figures, the stage cache) once.

Every epoch writes ``last.ckpt`` in ``checkpoint_dir``; calling again with the same directory
resumes from it (``ckpt_path="last"``), so a killed run continues from its last epoch and a
finished one returns at once. ``fit_config.json`` there records what the checkpoint was
trained with; a different config in the same directory is refused rather than mixed.

After training, the final network (eval mode, no augmentation) is evaluated on the training
frames and, when given, the validation frames; ``training_summary.json`` in ``checkpoint_dir``
holds those figures (``training_summary``), the returned model carries them as
``model.training_summary``, and a logger receives them as ``train/final_<key>``.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint
from lightning.pytorch.loggers import Logger
from lightning.pytorch.plugins.environments import LightningEnvironment
from lightning.pytorch.strategies import DDPStrategy, Strategy
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader

from mvvbench.base.threads import fixed_threads
from mvvbench.models.augment import Representation, representation_of
from mvvbench.models.cnn1 import CNN1
from mvvbench.models.cnn2 import CNN2
from mvvbench.models.data import (
    HistogramDataModule,
    HistogramSet,
    Task,
    make_loader,
    shell_statistics,
)
from mvvbench.models.network import OPTIMISER_SETTINGS, HistogramNetwork
from mvvbench.models.settings import computing_settings

Network = TypeVar("Network", bound=HistogramNetwork)
_CONFIG_FILE = "fit_config.json"
SUMMARY_FILE = "training_summary.json"
STRATEGIES = ("auto", "ddp")


def _sections(cfg: Mapping[str, Any] | DictConfig) -> dict[str, dict[str, Any]]:
    root = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(dict(cfg))
    missing = [name for name in ("model", "augment", "train") if name not in root]
    if missing:
        raise ValueError(f"training config lacks section(s) {missing}; it has {sorted(root.keys())}")
    return {name: OmegaConf.to_container(root[name], resolve=True) for name in ("model", "augment", "train")}  # type: ignore[misc]


def network_kwargs(sections: dict[str, dict[str, Any]], in_channels: int, representation: Representation = "spatial") -> dict[str, Any]:
    """The ``HistogramNetwork`` keyword arguments a config describes: the ``model.network`` and
    ``augment`` nodes whole, ``model.fc``, the ``train`` settings of ``OPTIMISER_SETTINGS``, and the
    histograms' ``in_channels`` and ``representation`` (``spatial`` | ``dft``, ``augment.representation_of``)."""
    model, train = sections["model"], sections["train"]
    return {
        "descriptor_network": model["network"],
        "in_channels": in_channels,
        "representation": representation,
        "fc_width": model["fc"],
        "augment": sections["augment"],
        **{key: train[key] for key in OPTIMISER_SETTINGS},
    }


def _check_or_record_config(checkpoint_dir: Path, record: dict[str, Any]) -> None:
    path = checkpoint_dir / _CONFIG_FILE
    text = json.dumps(record, indent=2, sort_keys=True)
    if path.exists() and (checkpoint_dir / "last.ckpt").exists():
        previous = json.loads(path.read_text())
        if previous != json.loads(text):
            changed = sorted(k for k in set(previous) | set(record) if previous.get(k) != record.get(k))
            raise ValueError(
                f"{checkpoint_dir}: holds a checkpoint trained with a different config (sections {changed} "
                f"differ, see {path}); use a fresh checkpoint_dir"
            )
    path.write_text(text)


def _parallelism(train: dict[str, Any]) -> tuple[int, str | Strategy]:
    """``train.devices`` (a count) and the Lightning strategy of ``train.strategy`` (module docstring)."""
    devices, name = train["devices"], str(train["strategy"])
    if not isinstance(devices, int) or devices < 1:
        raise ValueError(f"train.devices must be a count >= 1, got {devices!r}")
    if name not in STRATEGIES:
        raise ValueError(f"train.strategy must be one of {'|'.join(STRATEGIES)}, got {name!r}")
    if devices == 1:
        return 1, "auto"
    if name != "ddp":
        raise ValueError(f"train.devices={devices} needs train.strategy=ddp")
    if int(train["batch_size"]) % devices:
        raise ValueError(f"train.batch_size={train['batch_size']} does not split over train.devices={devices}")
    if multiprocessing.get_start_method(allow_none=True) not in (None, *multiprocessing.get_all_start_methods()):
        # A spawned rank inherits the start method of a parallel launcher's worker (joblib's loky) and cannot start.
        raise ValueError(
            "train.strategy=ddp cannot spawn its ranks inside a joblib launcher worker; "
            "use hydra/launcher=basic or submitit_slurm (docs/scale_out.md)"
        )
    # This process starts the ranks itself: a scheduler's environment (SLURM) must not assign them.
    return devices, DDPStrategy(start_method="spawn", cluster_environment=LightningEnvironment())


class EpochCheckpoint(ModelCheckpoint):
    """``last.ckpt`` (a link to ``epoch=NNN.ckpt``) every ``every`` epochs and after the last one: a
    resumed fit repeats at most ``every - 1`` epochs, and the finished fit's state is always on disk.
    Each save writes the weights and the optimiser's state (about 23 MB for CNN2-small at FC 1K)."""

    def __init__(self, dirpath: Path, *, every: int) -> None:
        if every < 1:
            raise ValueError(f"train.checkpoint_every_epochs must be >= 1, got {every}")
        super().__init__(dirpath=dirpath, filename="{epoch:03d}", save_last="link", save_top_k=1)
        self.every = every

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        epoch = trainer.current_epoch + 1
        if epoch % self.every == 0 or (trainer.max_epochs is not None and epoch >= trainer.max_epochs):
            super().on_train_epoch_end(trainer, pl_module)


class _TorchThreads(Callback):
    """``torch.set_num_threads`` in every spawned DDP rank (this process fixes its own: ``fixed_threads``)."""

    def __init__(self, threads: int) -> None:
        self.threads = threads

    def setup(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        torch.set_num_threads(self.threads)


def _fit(
    model: Network,
    task: Task,
    train_data: HistogramSet,
    val_data: HistogramSet | None,
    sections: dict[str, dict[str, Any]],
    checkpoint_dir: Path | str,
    logger: Logger | None,
    callbacks: Sequence[Callback],
    extra_record: dict[str, Any],
) -> Network:
    train = sections["train"]
    checkpoint_dir = Path(checkpoint_dir)
    checkpoint_dir.mkdir(parents=True, exist_ok=True)
    _check_or_record_config(
        checkpoint_dir,
        {
            "task": task,
            "model": sections["model"],
            "augment": sections["augment"],
            "train": computing_settings(train),
            "data": {
                "train_frames": len(train_data),
                "val_frames": 0 if val_data is None else len(val_data),
                "histogram_shape": list(train_data.histogram_shape),
            },
            **extra_record,
        },
    )
    devices, strategy = _parallelism(train)
    datamodule = HistogramDataModule(
        train_data, val_data, task=task, batch_size=int(train["batch_size"]) // devices, num_workers=int(train["num_workers"])
    )
    epochs, step = fit_checkpointed(
        model,
        datamodule,
        devices=devices,
        strategy=strategy,
        epochs=int(train["epochs"]),
        train=train,
        checkpoint_dir=checkpoint_dir,
        logger=logger,
        callbacks=callbacks,
        validate=val_data is not None and len(val_data) > 0,
    )
    write_training_summary(
        model, training_summary(model, task, train_data, val_data, epochs=epochs), checkpoint_dir=checkpoint_dir, logger=logger, step=step
    )
    return model


def fit_checkpointed(
    model: L.LightningModule,
    data: L.LightningDataModule | DataLoader,
    *,
    devices: int,
    strategy: str | Strategy,
    epochs: int,
    train: Mapping[str, Any],
    checkpoint_dir: Path,
    logger: Logger | None,
    callbacks: Sequence[Callback],
    validate: bool,
) -> tuple[int, int]:
    """Fit ``model`` for ``epochs`` epochs on ``data`` (a datamodule, or the training loader) with
    Lightning's Trainer, as ``train`` says (``accelerator``, ``precision``, ``deterministic``,
    ``threads``, ``checkpoint_every_epochs``, ``enable_progress_bar``) on ``devices`` and ``strategy``
    (``_parallelism``), checkpointing into ``checkpoint_dir`` and resuming from its ``last.ckpt``.
    Call it inside the seed and thread settings. Returns (epochs run, optimiser steps); the model is
    left in eval mode."""
    if logger is not None and devices > 1:
        getattr(logger, "experiment", None)  # create the run now: rank 0 and this process then share it
    threads = [_TorchThreads(int(train["threads"]))] if devices > 1 else []
    trainer = L.Trainer(
        max_epochs=int(epochs),
        accelerator=train["accelerator"],
        devices=devices,
        strategy=strategy,
        precision=train["precision"],
        deterministic=train["deterministic"],
        logger=logger if logger is not None else False,
        callbacks=[*callbacks, *threads, EpochCheckpoint(checkpoint_dir, every=int(train["checkpoint_every_epochs"]))],
        enable_progress_bar=bool(train["enable_progress_bar"]),
        enable_model_summary=False,
        num_sanity_val_steps=0,
        limit_val_batches=None if validate else 0,
        log_every_n_steps=1,
        default_root_dir=checkpoint_dir,
    )
    resume = "last" if (checkpoint_dir / "last.ckpt").exists() else None
    fit_data = {"datamodule": data} if isinstance(data, L.LightningDataModule) else {"train_dataloaders": data}
    # The trainer switches deterministic algorithms on for the whole process; put it back after.
    deterministic_before = (torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled())
    with warnings.catch_warnings():
        # num_workers=0 is deliberate (see HistogramDataModule); Lightning's hint about it is noise.
        warnings.filterwarnings("ignore", message=r".*does not have many workers.*")
        # fit_config.json lives beside the checkpoints on purpose.
        warnings.filterwarnings("ignore", message=r".*exists and is not empty.*")
        # grid_sample's backward (VOX's yaw augmentation) has no deterministic CUDA kernel; the cubes need no gradient.
        warnings.filterwarnings("ignore", message=r".*grid_sampler_3d_backward.*")
        try:
            trainer.fit(model, ckpt_path=resume, **fit_data)
        finally:
            torch.use_deterministic_algorithms(deterministic_before[0], warn_only=deterministic_before[1])
    model.eval()
    if devices > 1:  # the ranks' loop progress stays with them; their last checkpoint has it
        saved = torch.load(checkpoint_dir / "last.ckpt", map_location="cpu", weights_only=True)
        return int(saved["epoch"]) + 1, int(saved["global_step"])
    return trainer.current_epoch, trainer.global_step


def write_training_summary(
    model: L.LightningModule, summary: dict[str, Any], *, checkpoint_dir: Path, logger: Logger | None, step: int
) -> None:
    """Keep a fit's ``summary`` (it has ``epochs``): ``training_summary.json`` in ``checkpoint_dir``,
    ``model.training_summary``, and its float figures logged as ``train/final_<key>`` at ``step``."""
    (checkpoint_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2))
    if logger is not None:
        final = {f"train/final_{k}": float(v) for k, v in summary.items() if isinstance(v, float)}
        logger.log_metrics({**final, "epoch": max(0, int(summary["epochs"]) - 1)}, step=step)
        logger.save()
    model.training_summary = summary


def _evaluate(model: HistogramNetwork, task: Task, data: HistogramSet, prefix: str, mean_pose: torch.Tensor | None) -> dict[str, float]:
    """Loss and accuracy (classification) or MPJPE (regression) of ``model`` over ``data``, no augmentation."""

    def mpjpe_sum_mm(estimate: torch.Tensor, targets: torch.Tensor) -> float:
        return 1000.0 * torch.linalg.vector_norm(estimate - targets, dim=-1).mean(dim=-1).sum().item()

    total_loss, total_score, total_mean_pose = 0.0, 0.0, 0.0
    with torch.inference_mode():
        for histograms, targets in make_loader(data, task, batch_size=256, shuffle=False):
            histograms, targets = histograms.to(model.device), targets.to(model.device)
            outputs = model(histograms)
            if task == "classification":
                total_loss += torch.nn.functional.cross_entropy(outputs, targets, reduction="sum").item()
                total_score += (outputs.argmax(dim=1) == targets).sum().item()
            else:
                total_loss += torch.nn.functional.mse_loss(outputs, targets, reduction="sum").item() / outputs[0].numel()
                total_score += mpjpe_sum_mm(outputs, targets)
                total_mean_pose += mpjpe_sum_mm(mean_pose.to(targets).expand_as(targets), targets)
    n = len(data)
    if task == "classification":
        return {f"{prefix}loss": total_loss / n, f"{prefix}accuracy": total_score / n}
    return {f"{prefix}loss": total_loss / n, f"{prefix}mpjpe_mm": total_score / n, f"{prefix}mean_pose_mpjpe_mm": total_mean_pose / n}


def training_summary(
    model: HistogramNetwork, task: Task, train_data: HistogramSet, val_data: HistogramSet | None, *, epochs: int
) -> dict[str, Any]:
    """The final figures of a trained network on its un-augmented training (and validation) frames.

    Keys: ``task``, ``epochs``, ``train_frames``, and per set (``train_`` and, with a non-empty
    validation set, ``val_``): classification ``loss`` (cross entropy, nats) and ``accuracy``
    (in [0, 1]); regression ``loss`` (MSE over the 63 coordinates, m^2), ``mpjpe_mm`` and
    ``mean_pose_mpjpe_mm`` (the MPJPE of always answering the mean training pose relative to
    the centroid: a network that collapses to the mean scores about this). With a validation
    set also ``val_frames``.
    """
    was_training = model.training
    model.eval()
    mean_pose = None
    if task == "regression":
        mean_pose = torch.from_numpy(train_data.relative_positions(np.arange(len(train_data))).mean(axis=0))
    try:
        summary: dict[str, Any] = {"task": task, "epochs": int(epochs), "train_frames": len(train_data)}
        summary.update(_evaluate(model, task, train_data, "train_", mean_pose))
        if val_data is not None and len(val_data):
            summary["val_frames"] = len(val_data)
            summary.update(_evaluate(model, task, val_data, "val_", mean_pose))
    finally:
        model.train(was_training)
    return summary


def _weights_digest(module: HistogramNetwork) -> str:
    digest = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def _prepare(
    train_data: HistogramSet,
    val_data: HistogramSet | None,
    cfg: Mapping[str, Any] | DictConfig,
) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    sections = _sections(cfg)
    L.seed_everything(int(sections["train"]["seed"]), workers=True, verbose=False)
    kwargs = network_kwargs(
        sections, in_channels=train_data.histogram_shape[0], representation=representation_of(train_data.histogram_shape)
    )
    if val_data is not None and val_data.histogram_shape != train_data.histogram_shape:
        raise ValueError(
            f"{val_data.source}: validation histograms {val_data.histogram_shape} differ from "
            f"training histograms {train_data.histogram_shape}"
        )
    if sections["augment"]["name"] != "none" and kwargs["representation"] == "dft":
        warnings.warn(
            "DFT histograms are invariant to longitude rolls: DA1's roll is skipped (DA2's noise and blur still apply)", stacklevel=3
        )
    return sections, kwargs


def _standardise_from(model: HistogramNetwork, data: HistogramSet, train: dict[str, Any]) -> None:
    mean, std = shell_statistics(data, max_frames=int(train["stats_frames"]))
    model.set_input_statistics(mean, std)


def fit_cnn1(
    train_data: HistogramSet,
    val_data: HistogramSet | None,
    cfg: Mapping[str, Any] | DictConfig,
    *,
    checkpoint_dir: Path | str,
    logger: Logger | None = None,
    callbacks: Sequence[Callback] = (),
) -> CNN1:
    """Train CNN1 on the labelled frames (``pose_class >= 0``) of ``train_data``.

    Args:
        train_data, val_data: frames with ``pose_class``; val_data may be None (no validation).
        cfg: the ``model``, ``augment`` and ``train`` sections (module docstring).
        checkpoint_dir: where ``last.ckpt`` goes, and is resumed from.
        logger: a Lightning logger (e.g. MLFlowLogger) for the per-epoch metrics, or None.
        callbacks: extra Lightning callbacks (the checkpoint callback is always added).

    Returns:
        The trained CNN1 in eval mode (on the device it trained on).
    """
    train_data = train_data.labelled()
    val_data = None if val_data is None else val_data.labelled()
    sections, kwargs = _prepare(train_data, val_data, cfg)
    model = sections["model"]
    cnn1 = CNN1(int(model["num_classes"]), descriptor_layer=str(model["descriptor_layer"]), **kwargs)
    with fixed_threads(int(sections["train"]["threads"])):
        _standardise_from(cnn1, train_data, sections["train"])
        return _fit(cnn1, "classification", train_data, val_data, sections, checkpoint_dir, logger, callbacks, {})


def fit_cnn2(
    train_data: HistogramSet,
    val_data: HistogramSet | None,
    cfg: Mapping[str, Any] | DictConfig,
    *,
    checkpoint_dir: Path | str,
    logger: Logger | None = None,
    init_from: CNN1 | None = None,
    callbacks: Sequence[Callback] = (),
) -> CNN2:
    """Train CNN2 to regress joint positions relative to the centroid.

    Args:
        train_data, val_data: frames with ``joint_positions`` and ``centroids``; val_data may be None.
        cfg: the ``model``, ``augment`` and ``train`` sections (module docstring).
        checkpoint_dir: where ``last.ckpt`` goes, and is resumed from.
        logger: a Lightning logger for the per-epoch metrics, or None.
        callbacks: extra Lightning callbacks (the checkpoint callback is always added).
        init_from: a trained CNN1 of the same trunk shape: its conv and FC weights and input
            standardisation start CNN2 (the head starts fresh); None trains from scratch.
            Either way the target standardisation comes from ``train_data``.

    Returns:
        The trained CNN2 in eval mode (on the device it trained on).
    """
    sections, kwargs = _prepare(train_data, val_data, cfg)
    for size in ("epochs", "batch_size"):  # null: CNN2 trains with CNN1's
        if sections["train"][f"cnn2_{size}"] is not None:
            sections["train"][size] = int(sections["train"][f"cnn2_{size}"])
    cnn2 = CNN2(**kwargs)
    cnn2.set_target_statistics(train_data.relative_positions(np.arange(len(train_data))))
    with fixed_threads(int(sections["train"]["threads"])):
        if init_from is None:
            _standardise_from(cnn2, train_data, sections["train"])
        else:
            cnn2.init_from(init_from)
        return _fit(
            cnn2,
            "regression",
            train_data,
            val_data,
            sections,
            checkpoint_dir,
            logger,
            callbacks,
            {"init_from_cnn1": None if init_from is None else _weights_digest(init_from)},
        )


_MODEL_CLASSES: dict[str, type[HistogramNetwork]] = {"CNN1": CNN1, "CNN2": CNN2}


def save_model(model: CNN1 | CNN2, path: Path | str) -> Path:
    """Write the weights, input standardisation and hyperparameters (no optimiser state) to ``path``.

    The file loads with ``load_model`` or ``CNN1.load_from_checkpoint`` / ``CNN2.load_from_checkpoint``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "hyper_parameters": dict(model.hparams),
            "mvvbench_model": type(model).__name__,
            "pytorch-lightning_version": L.__version__,
        },
        path,
    )
    return path


def load_model(path: Path | str, *, map_location: str | torch.device = "cpu") -> CNN1 | CNN2:
    """A CNN1 or CNN2 from ``save_model``'s file or a training checkpoint (``last.ckpt``), in eval mode."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such model file")
    saved = torch.load(path, map_location="cpu", weights_only=True)
    kind = saved.get("mvvbench_model")
    if kind not in _MODEL_CLASSES:
        raise ValueError(f"{path}: not a CNN1/CNN2 checkpoint (model kind {kind!r})")
    if "descriptor_network" not in saved.get("hyper_parameters", {}):
        raise ValueError(f"{path}: a {kind} saved before the network had its model.network node; retrain it (rerun its stage)")
    return _MODEL_CLASSES[kind].load_from_checkpoint(path, map_location=map_location).eval()  # type: ignore[return-value]
