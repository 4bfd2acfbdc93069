"""VOX3D: VOX's 3D trunk as a pose classifier (Table 1's counterpart of Table 2's VOX; beyond the paper).

The input is VOX's: the ``kind: cube`` representation, per frame a (1, S, S, S) float32 occupancy
cube about the weighted centroid, array axes (x, y, z), Z up (``mvvbench.models.vox``). The trunk
is VOX's encoder (``mvvbench.models.vox.encoder_layers``, the same ``channels``); its deepest level
(side ``S / 2**(levels - 1)``) is average-pooled to 2 x 2 x 2 cells and flattened: that is the
**descriptor**, ``8 * channels[-1]`` floats, which Table 1's VOX3D+SVM rung classifies as
CNN1+DA2+SVM does CNN1's FC2. Dropout and one linear layer give the class logits.

Training augments by a yaw uniform in ``[-yaw_deg, yaw_deg]`` degrees about the vertical through
the centroid (``rotate_volume_about_vertical``; a pose class does not change with the facing). At
180 it would be the volume's counterpart of CNN1's DA1; measured, a narrower range learns better
(``conf/vox3d/default.yaml``).

``cfg`` of :func:`fit_vox3d` has two sections: ``vox3d`` (``conf/vox3d/default.yaml``: the keys of
``VOX3D_SETTINGS``) and ``train`` (``conf/train/default.yaml``: the seed, threads and where it runs,
as VOX reads them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig
from torch import nn
from torch.utils.data import Dataset
from tqdm.auto import tqdm

from mvvbench.base.threads import fixed_threads
from mvvbench.models.network import OPTIMIZERS, SCHEDULERS, HistogramNetwork
from mvvbench.models.vox import encoder_layers, rotate_volume_about_vertical
from mvvbench.models.vox_training import check_cubes, fit_cube_network, load_cube_network, save_cube_network, training_sections

VOX3D_SETTINGS = (
    "channels",
    "dropout",
    "epochs",
    "batch_size",
    "optimizer",
    "lr",
    "momentum",
    "weight_decay",
    "scheduler",
    "warmup_epochs",
    "yaw_deg",
)
_POOLED_SIDE = 2  # the descriptor's cells per axis


class Vox3DNet(nn.Module):
    """Occupancy cube -> (descriptor, class logits).

    ``forward``: (B, 1, S, S, S) float32, S a multiple of ``2**(len(channels) - 1)`` -> (B, C) logits;
    :meth:`descriptor`: (B, 8 * channels[-1]) the pooled trunk features the logits are read from.
    """

    def __init__(self, *, channels: Sequence[int], num_classes: int, dropout: float) -> None:
        super().__init__()
        if num_classes < 2 or not 0.0 <= dropout < 1.0:
            raise ValueError(f"need num_classes >= 2 and 0 <= dropout < 1, got {num_classes}, {dropout}")
        self.stem, self.down = encoder_layers(channels)
        self.channels = tuple(int(c) for c in channels)
        self.pool = nn.AdaptiveAvgPool3d(_POOLED_SIDE)
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(_POOLED_SIDE**3 * self.channels[-1], int(num_classes)))

    @property
    def divisor(self) -> int:
        """S must be a multiple of this."""
        return 2 ** (len(self.channels) - 1)

    @property
    def descriptor_size(self) -> int:
        return _POOLED_SIDE**3 * self.channels[-1]

    def descriptor(self, cubes: torch.Tensor) -> torch.Tensor:
        if cubes.ndim != 5 or cubes.shape[1] != 1 or len(set(cubes.shape[2:])) != 1 or cubes.shape[2] % self.divisor:
            raise ValueError(f"expected cubes (B, 1, S, S, S) with S a multiple of {self.divisor}, got {tuple(cubes.shape)}")
        x = self.stem(cubes)
        for block in self.down:
            x = block(x)
        return self.pool(x).flatten(1)

    def forward(self, cubes: torch.Tensor) -> torch.Tensor:
        return self.head(self.descriptor(cubes))


class Vox3DModel(L.LightningModule):
    """Vox3DNet, cross entropy and the yaw augmentation.

    Args:
        channels, num_classes, dropout: :class:`Vox3DNet`'s.
        yaw_deg: augmentation range, degrees (0: none).
        optimizer, lr, momentum, weight_decay, scheduler, warmup_epochs: as CNN1's
            (``HistogramNetwork.configure_optimizers``).

    Logged per epoch: ``train/loss`` (nats) and ``train/accuracy`` (augmented batches).
    """

    def __init__(
        self,
        *,
        channels: Sequence[int],
        num_classes: int,
        dropout: float,
        yaw_deg: float,
        optimizer: str,
        lr: float,
        momentum: float,
        weight_decay: float,
        scheduler: str,
        warmup_epochs: float,
    ) -> None:
        super().__init__()
        if optimizer not in OPTIMIZERS or scheduler not in SCHEDULERS:
            raise ValueError(
                f"vox3d.optimizer must be one of {OPTIMIZERS} and vox3d.scheduler one of {SCHEDULERS}, got {optimizer!r}, {scheduler!r}"
            )
        if yaw_deg < 0:
            raise ValueError(f"vox3d.yaw_deg must be >= 0, got {yaw_deg}")
        self.save_hyperparameters()
        self.net = Vox3DNet(channels=list(channels), num_classes=int(num_classes), dropout=float(dropout))
        self.yaw_deg = float(yaw_deg)
        # The names HistogramNetwork.configure_optimizers reads.
        self.optimizer_name, self.lr, self.momentum, self.weight_decay = optimizer, lr, momentum, weight_decay
        self.scheduler_name, self.warmup_epochs = scheduler, warmup_epochs

    configure_optimizers = HistogramNetwork.configure_optimizers
    on_save_checkpoint = HistogramNetwork.on_save_checkpoint
    on_load_checkpoint = HistogramNetwork.on_load_checkpoint

    def forward(self, cubes: torch.Tensor) -> torch.Tensor:
        return self.net(cubes)

    def training_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> torch.Tensor:
        cubes, labels = batch
        if self.yaw_deg > 0:
            angles = (torch.rand(len(cubes), dtype=torch.float64) * 2 - 1) * math.radians(self.yaw_deg)
            cubes = rotate_volume_about_vertical(cubes, angles)
        logits = self.net(cubes)
        loss = F.cross_entropy(logits, labels)
        n = len(cubes)
        self.log("train/loss", loss, on_step=False, on_epoch=True, batch_size=n)
        self.log("train/accuracy", (logits.argmax(1) == labels).float().mean(), on_step=False, on_epoch=True, batch_size=n)
        return loss


class LabelledCubes(Dataset):
    """(cubes (B, 1, S, S, S) float32, labels (B,) int64) batches of the rows ``frames`` of arrays that
    may be memory-mapped; one sorted read per batch."""

    def __init__(self, cubes: np.ndarray, labels: np.ndarray, frames: np.ndarray) -> None:
        self.cubes, self.labels, self.frames = cubes, np.asarray(labels, dtype=np.int64), np.asarray(frames, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.frames)

    def __getitems__(self, indices: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
        rows = self.frames[np.sort(np.asarray(indices, dtype=np.int64))]
        return torch.from_numpy(np.ascontiguousarray(self.cubes[rows], dtype=np.float32)), torch.from_numpy(self.labels[rows])


def vox3d_model(vox3d: Mapping[str, Any], *, num_classes: int) -> Vox3DModel:
    """A fresh Vox3DModel of a ``vox3d`` section (``conf/vox3d/*.yaml``)."""
    return Vox3DModel(
        channels=vox3d["channels"],
        num_classes=int(num_classes),
        dropout=float(vox3d["dropout"]),
        yaw_deg=float(vox3d["yaw_deg"]),
        **{key: vox3d[key] for key in ("optimizer", "lr", "momentum", "weight_decay", "scheduler", "warmup_epochs")},
    )


def fit_vox3d(
    train_cubes: np.ndarray,
    train_labels: np.ndarray,
    cfg: Mapping[str, Any] | DictConfig,
    *,
    num_classes: int,
    checkpoint_dir: Path | str,
    logger: Logger | None = None,
    callbacks: Sequence[Callback] = (),
) -> Vox3DModel:
    """Train VOX3D to tell the pose classes of the occupancy cubes apart.

    Args:
        train_cubes: (F, 1, S, S, S) float32 occupancy cubes, may be memory-mapped.
        train_labels: (F,) pose classes in [0, num_classes).
        cfg: the ``vox3d`` and ``train`` sections (module docstring).
        checkpoint_dir: where ``last.ckpt`` goes, and is resumed from.
    Returns:
        The trained model in eval mode, with ``training_summary`` (``task``, ``epochs``,
        ``train_frames``, ``train_accuracy``: on the un-augmented training frames, a fraction).
    """
    sections = training_sections(cfg, "vox3d", VOX3D_SETTINGS)
    vox3d, train = sections["vox3d"], sections["train"]
    labels = np.asarray(train_labels)
    check_cubes(train_cubes)
    if labels.shape != (len(train_cubes),) or labels.min() < 0 or labels.max() >= num_classes:
        raise ValueError(f"expected ({len(train_cubes)},) labels in [0, {num_classes}), got shape {labels.shape}")

    def summarise(model: Vox3DModel, epochs: int) -> dict[str, Any]:
        scores = vox3d_class_scores(model, train_cubes, progress=False, threads=int(train["threads"]))
        return {
            "task": "vox3d",
            "epochs": int(epochs),
            "train_frames": len(train_cubes),
            "train_accuracy": float(np.mean(scores.argmax(1) == labels)),
        }

    return fit_cube_network(
        lambda: vox3d_model(vox3d, num_classes=num_classes),
        LabelledCubes(train_cubes, labels, np.arange(len(train_cubes))),
        network="vox3d",
        settings=vox3d,
        train=train,
        data_record={"train_frames": len(train_cubes), "cube_shape": list(train_cubes.shape[1:]), "num_classes": int(num_classes)},
        checkpoint_dir=checkpoint_dir,
        logger=logger,
        callbacks=callbacks,
        summarise=summarise,
    )


def _batched(model: Vox3DModel, cubes: np.ndarray, read: str, *, batch_size: int, progress: bool, threads: int) -> np.ndarray:
    if cubes.ndim != 5 or cubes.shape[1] != 1:
        raise ValueError(f"expected cubes (N, 1, S, S, S), got {tuple(cubes.shape)}")
    was_training = model.training
    model.eval()
    out = []
    try:
        with torch.inference_mode(), fixed_threads(threads):
            for start in tqdm(range(0, len(cubes), batch_size), desc=f"VOX3D {read}", disable=not progress, leave=False):
                batch = torch.from_numpy(np.array(cubes[start : start + batch_size], dtype=np.float32)).to(model.device)
                values = model.net.descriptor(batch) if read == "descriptors" else torch.softmax(model.net(batch), dim=1)
                out.append(values.double().cpu().numpy())
    finally:
        model.train(was_training)
    width = model.net.descriptor_size if read == "descriptors" else model.net.head[-1].out_features
    return np.concatenate(out) if out else np.zeros((0, width))


def vox3d_class_scores(
    model: Vox3DModel, cubes: np.ndarray, *, batch_size: int = 64, progress: bool = True, threads: int = 1
) -> np.ndarray:
    """(N, C) float64 softmax class probabilities of (N, 1, S, S, S) cubes, on ``threads`` threads
    (the 3D convolutions' sums depend on the count; one by default, as VOX's predictions)."""
    return _batched(model, cubes, "scores", batch_size=batch_size, progress=progress, threads=threads)


def vox3d_descriptors(model: Vox3DModel, cubes: np.ndarray, *, batch_size: int = 64, progress: bool = True, threads: int = 1) -> np.ndarray:
    """(N, 8 * channels[-1]) float64 pooled trunk features of (N, 1, S, S, S) cubes (module docstring)."""
    return _batched(model, cubes, "descriptors", batch_size=batch_size, progress=progress, threads=threads)


def save_vox3d(model: Vox3DModel, path: Path | str) -> Path:
    """Weights and hyperparameters (no optimiser state) to ``path``; :func:`load_vox3d` reads it."""
    return save_cube_network(model, path)


def load_vox3d(path: Path | str, *, map_location: str | torch.device = "cpu") -> Vox3DModel:
    """A Vox3DModel from :func:`save_vox3d`'s file or a training checkpoint, in eval mode."""
    return load_cube_network(Vox3DModel, path, label="VOX3D", map_location=map_location)
