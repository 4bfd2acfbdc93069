"""Training and prediction of VOX (``mvvbench.models.vox``): a Lightning module, ``fit_vox``, predictors.

``cfg`` is a mapping (DictConfig or dict) with two sections:

- ``vox`` (``conf/vox/*.yaml``): the network (``channels``, ``heatmap_stride``, ``rotation_head``),
  the losses' weights (``rotation_weight``, ``heatmap_weight``, ``heatmap_sigma``), the recipe (``epochs``, ``batch_size``, ``optimizer``, ``lr``,
  ``momentum``, ``weight_decay``, ``scheduler``, ``warmup_epochs``) and the augmentation
  (``yaw_deg``);
- ``train`` (``conf/train/default.yaml``, as CNN2 reads it): ``seed``, ``threads``,
  ``accelerator``, ``devices``, ``strategy``, ``precision``, ``deterministic``, ``num_workers``,
  ``enable_progress_bar``. Its sizes (``epochs``, ``batch_size``, ...) are CNN1/CNN2's, not read here.

Checkpoints follow ``mvvbench.models.train``: ``last.ckpt`` every epoch in ``checkpoint_dir``,
resumed from on a second call, ``fit_config.json`` refusing a different config in the same
folder, ``training_summary.json`` with the final network's figures on its un-augmented
training frames (``train_mpjpe_mm``, ``train_mean_pose_mpjpe_mm`` and, with a rotation head,
``train_angle_error_deg``).

Targets: positions relative to each frame's centroid mu, (N, 21, 3) metres, world axes; with a
rotation head also the local rotations (N, 21, 4) wxyz. The yaw augmentation turns a training
cube, its positions and its root rotation by one angle drawn per frame, uniform in
``[-yaw_deg, yaw_deg]`` degrees about +Z through mu; the other joints' rotations are relative to
their parents and do not change.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, Dataset
from tqdm.auto import tqdm

from mvvbench.base.threads import fixed_threads
from mvvbench.models.network import OPTIMIZERS, SCHEDULERS, HistogramNetwork
from mvvbench.models.settings import computing_settings
from mvvbench.models.train import _check_or_record_config, _parallelism, fit_checkpointed, write_training_summary
from mvvbench.models.vox import (
    VoxNet,
    heatmap_loss,
    matrix_to_quaternion,
    position_loss,
    quaternion_to_matrix,
    rotate_about_vertical,
    rotation_6d_to_matrix,
    soft_argmax_3d,
    yaw_matrices,
)
from mvvbench.skeleton.joints import NUM_JOINTS

# The ``train`` settings a VOX fit reads (what it computes and where it runs; the rest are CNN1/CNN2's sizes).
TRAIN_SETTINGS = ("seed", "threads", "accelerator", "devices", "strategy", "precision", "deterministic")
VOX_SETTINGS = (
    "channels",
    "heatmap_stride",
    "rotation_head",
    "rotation_weight",
    "heatmap_weight",
    "heatmap_sigma",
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


class VoxModel(L.LightningModule):
    """VoxNet, soft-argmax to positions relative to mu, the losses and the yaw augmentation.

    Args:
        channels, heatmap_stride, rotation_head: :class:`~mvvbench.models.vox.VoxNet`'s.
        half_side_m: R, the cubes' half-side, metres (``representation.histogram.r_max_m``).
        yaw_deg: augmentation range, degrees (0: none).
        rotation_weight: weight of the rotation loss (mean squared Frobenius distance of the local
            rotation matrices, dimensionless) beside the position loss (MPJPE, metres).
        heatmap_weight: weight of :func:`~mvvbench.models.vox.heatmap_loss` (nats; 0: none), a
            Gaussian of ``heatmap_sigma`` heatmap cells about each target.
        optimizer, lr, momentum, weight_decay, scheduler, warmup_epochs: as CNN1/CNN2's
            (``mvvbench.models.network.HistogramNetwork``, whose ``configure_optimizers`` this uses).

    ``forward``: (B, 1, S, S, S) cubes -> (B, 21, 3) positions relative to mu, metres, and with a
    rotation head (B, 21, 3, 3) local rotation matrices.

    Logged per epoch: ``train/loss``, ``train/mpjpe_mm`` (augmented batches) and with a rotation
    head ``train/rotation_loss``.
    """

    def __init__(
        self,
        *,
        channels: Sequence[int],
        heatmap_stride: int,
        rotation_head: bool,
        half_side_m: float,
        yaw_deg: float,
        rotation_weight: float,
        heatmap_weight: float,
        heatmap_sigma: float,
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
                f"vox.optimizer must be one of {OPTIMIZERS} and vox.scheduler one of {SCHEDULERS}, got {optimizer!r}, {scheduler!r}"
            )
        if not half_side_m > 0 or yaw_deg < 0 or rotation_weight < 0 or heatmap_weight < 0 or not heatmap_sigma > 0:
            raise ValueError(
                "need half_side_m > 0, yaw_deg >= 0, rotation_weight >= 0, heatmap_weight >= 0, heatmap_sigma > 0; got "
                f"{half_side_m}, {yaw_deg}, {rotation_weight}, {heatmap_weight}, {heatmap_sigma}"
            )
        self.save_hyperparameters()
        self.net = VoxNet(channels=list(channels), heatmap_stride=heatmap_stride, rotation_head=rotation_head)
        self.half_side_m, self.yaw_deg, self.rotation_weight = float(half_side_m), float(yaw_deg), float(rotation_weight)
        self.heatmap_weight, self.heatmap_sigma = float(heatmap_weight), float(heatmap_sigma)
        # The names HistogramNetwork.configure_optimizers reads.
        self.optimizer_name, self.lr, self.momentum, self.weight_decay = optimizer, lr, momentum, weight_decay
        self.scheduler_name, self.warmup_epochs = scheduler, warmup_epochs

    configure_optimizers = HistogramNetwork.configure_optimizers
    # RNG states in the checkpoints, so that a resumed fit draws what an uninterrupted one would.
    on_save_checkpoint = HistogramNetwork.on_save_checkpoint
    on_load_checkpoint = HistogramNetwork.on_load_checkpoint

    @property
    def has_rotations(self) -> bool:
        return self.net.rotations is not None

    def forward(self, cubes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        positions, matrices, _ = self._outputs(cubes)
        return positions, matrices

    def _outputs(self, cubes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """(positions (B, 21, 3) metres, rotation matrices (B, 21, 3, 3) or None, heatmap logits)."""
        out = self.net(cubes)
        heatmaps, features = out if self.has_rotations else (out, None)
        _, positions = soft_argmax_3d(heatmaps, half_side_m=self.half_side_m)
        return positions, None if features is None else rotation_6d_to_matrix(features), heatmaps

    def training_step(self, batch: tuple[torch.Tensor, ...], batch_idx: int) -> torch.Tensor:
        cubes, positions, *rotations = batch
        angles = None
        if self.yaw_deg > 0:
            angles = (torch.rand(len(cubes), dtype=torch.float64) * 2 - 1) * math.radians(self.yaw_deg)
            cubes, positions = rotate_about_vertical(cubes, positions, angles)
        estimate, matrices, heatmaps = self._outputs(cubes)
        loss = position_loss(estimate, positions)
        n = len(cubes)
        self.log("train/mpjpe_mm", 1000.0 * loss, on_step=False, on_epoch=True, batch_size=n)
        if self.heatmap_weight > 0:
            entropy = heatmap_loss(heatmaps, positions, half_side_m=self.half_side_m, sigma_voxels=self.heatmap_sigma)
            self.log("train/heatmap_loss", entropy, on_step=False, on_epoch=True, batch_size=n)
            loss = loss + self.heatmap_weight * entropy
        if matrices is not None:
            truth = quaternion_to_matrix(rotations[0])
            if angles is not None:
                root = yaw_matrices(angles).to(truth) @ truth[:, 0]
                truth = torch.cat([root[:, None], truth[:, 1:]], dim=1)
            rotation_loss = (matrices - truth).pow(2).sum(dim=(-2, -1)).mean()
            self.log("train/rotation_loss", rotation_loss, on_step=False, on_epoch=True, batch_size=n)
            loss = loss + self.rotation_weight * rotation_loss
        self.log("train/loss", loss, on_step=False, on_epoch=True, batch_size=n)
        return loss


class CubeDataset(Dataset):
    """(cubes, positions[, rotations]) batches from arrays that may be memory-mapped; one sorted read per batch.

    Args:
        cubes: (F, 1, S, S, S) float32; positions: (F, 21, 3) metres relative to mu;
        rotations: (F, 21, 4) wxyz or None; frames: (N,) int64 rows of those arrays.
    """

    def __init__(self, cubes: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None, frames: np.ndarray) -> None:
        self.cubes, self.positions, self.rotations, self.frames = cubes, positions, rotations, np.asarray(frames, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.frames)

    def __getitems__(self, indices: Sequence[int]) -> tuple[torch.Tensor, ...]:
        rows = self.frames[np.sort(np.asarray(indices, dtype=np.int64))]
        batch = [np.ascontiguousarray(self.cubes[rows], dtype=np.float32), np.asarray(self.positions[rows], dtype=np.float32)]
        if self.rotations is not None:
            batch.append(np.asarray(self.rotations[rows], dtype=np.float32))
        return tuple(torch.from_numpy(array) for array in batch)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, ...]:
        return tuple(item[0] for item in self.__getitems__([index]))


def _already_batched(batch: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
    return batch


def training_sections(cfg: Mapping[str, Any] | DictConfig, network: str, settings: Sequence[str]) -> dict[str, dict[str, Any]]:
    """The ``network`` section (``vox`` or ``vox3d``, which must set every key of ``settings``) and the
    ``train`` section of ``cfg``, resolved to plain dicts."""
    root = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(dict(cfg))
    label = network.upper()
    missing = [name for name in (network, "train") if name not in root]
    if missing:
        raise ValueError(f"{label} training config lacks section(s) {missing}; it has {sorted(root.keys())}")
    sections = {name: OmegaConf.to_container(root[name], resolve=True) for name in (network, "train")}
    absent = [f"{network}.{key}" for key in settings if key not in sections[network]]
    if absent:
        raise ValueError(f"{label} training config lacks {absent} (conf/{network}/default.yaml sets every one)")
    return sections  # type: ignore[return-value]


def check_cubes(cubes: np.ndarray) -> None:
    """Refuse anything but a non-empty (F, 1, S, S, S) stack of cubes."""
    if cubes.ndim != 5 or cubes.shape[1] != 1 or len(set(cubes.shape[2:])) != 1 or len(cubes) == 0:
        raise ValueError(f"expected cubes (F, 1, S, S, S) with F > 0, got {tuple(cubes.shape)}")


def _check_inputs(cubes: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None) -> None:
    check_cubes(cubes)
    if positions.shape != (len(cubes), NUM_JOINTS, 3):
        raise ValueError(f"expected positions ({len(cubes)}, {NUM_JOINTS}, 3) relative to the centroids, got {tuple(positions.shape)}")
    if rotations is not None and rotations.shape != (len(cubes), NUM_JOINTS, 4):
        raise ValueError(f"expected rotations ({len(cubes)}, {NUM_JOINTS}, 4) wxyz, got {tuple(rotations.shape)}")


def vox_model(vox: Mapping[str, Any], *, half_side_m: float) -> VoxModel:
    """A fresh VoxModel of a ``vox`` section (``conf/vox/*.yaml``) for cubes of half-side ``half_side_m`` metres."""
    return VoxModel(
        channels=vox["channels"],
        heatmap_stride=int(vox["heatmap_stride"]),
        rotation_head=bool(vox["rotation_head"]),
        half_side_m=float(half_side_m),
        yaw_deg=float(vox["yaw_deg"]),
        rotation_weight=float(vox["rotation_weight"]),
        heatmap_weight=float(vox["heatmap_weight"]),
        heatmap_sigma=float(vox["heatmap_sigma"]),
        **{key: vox[key] for key in ("optimizer", "lr", "momentum", "weight_decay", "scheduler", "warmup_epochs")},
    )


def fit_vox(
    train_cubes: np.ndarray,
    train_targets: np.ndarray,
    cfg: Mapping[str, Any] | DictConfig,
    *,
    half_side_m: float,
    checkpoint_dir: Path | str,
    train_rotations: np.ndarray | None = None,
    logger: Logger | None = None,
    callbacks: Sequence[Callback] = (),
) -> VoxModel:
    """Train VOX to find the joints in the occupancy cubes.

    Args:
        train_cubes: (F, 1, S, S, S) float32 occupancy cubes (``kind: cube`` features' ``histograms``), may be memory-mapped.
        train_targets: (F, 21, 3) joint positions relative to each frame's centroid, metres.
        cfg: the ``vox`` and ``train`` sections (module docstring).
        half_side_m: the cubes' half-side R, metres (their features' ``representation.histogram.r_max_m``).
        checkpoint_dir: where ``last.ckpt`` goes, and is resumed from.
        train_rotations: (F, 21, 4) wxyz local rotations, needed by a rotation head (``vox.rotation_head``).
        logger: a Lightning logger for the per-epoch metrics, or None.
        callbacks: extra Lightning callbacks (the checkpoint callback is always added).
    Returns:
        The trained model in eval mode, with ``training_summary``.
    """
    sections = training_sections(cfg, "vox", VOX_SETTINGS)
    vox, train = sections["vox"], sections["train"]
    train_targets = np.asarray(train_targets)
    _check_inputs(train_cubes, train_targets, train_rotations)
    if vox["rotation_head"] and train_rotations is None:
        raise ValueError("vox.rotation_head is on: fit_vox needs train_rotations (F, 21, 4) wxyz")
    rotations = train_rotations if vox["rotation_head"] else None
    return fit_cube_network(
        lambda: vox_model(vox, half_side_m=half_side_m),
        CubeDataset(train_cubes, train_targets, rotations, np.arange(len(train_cubes))),
        network="vox",
        settings=vox,
        train=train,
        data_record={"train_frames": len(train_cubes), "cube_shape": list(train_cubes.shape[1:]), "half_side_m": float(half_side_m)},
        checkpoint_dir=checkpoint_dir,
        logger=logger,
        callbacks=callbacks,
        summarise=lambda model, epochs: vox_training_summary(model, train_cubes, train_targets, rotations, epochs=epochs),
    )


def fit_cube_network(
    build: Callable[[], L.LightningModule],
    dataset: Dataset,
    *,
    network: str,
    settings: Mapping[str, Any],
    train: Mapping[str, Any],
    data_record: dict[str, Any],
    checkpoint_dir: Path | str,
    logger: Logger | None,
    callbacks: Sequence[Callback],
    summarise: Callable[[Any, int], dict[str, Any]],
) -> Any:
    """Build and fit a cube network (VOX, VOX3D) on ``dataset``'s already-batched cubes, checkpointed
    and resumable as ``mvvbench.models.train``'s networks are.

    Args:
        build: makes the fresh network (called after seeding, on ``train.threads`` threads); its
            ``net.divisor`` must divide the cube side.
        network: its section's name (``vox``, ``vox3d``), which also names its task in the records.
        settings: that section (``epochs``, ``batch_size``, ``channels``, ...); train: ``train``'s.
        data_record: what ``fit_config.json`` records of the data (the cube shape first among them).
        summarise: (model, epochs run) -> the training summary (it has ``epochs``).
    Returns:
        The trained network in eval mode, with ``training_summary``.
    """
    checkpoint_dir = Path(checkpoint_dir)
    checkpoint_dir.mkdir(parents=True, exist_ok=True)
    record = {
        "task": network,
        network: dict(settings),
        "train": {key: computing_settings(train)[key] for key in TRAIN_SETTINGS},
        "data": data_record,
    }
    _check_or_record_config(checkpoint_dir, record)
    cube_side = int(data_record["cube_shape"][1])
    L.seed_everything(int(train["seed"]), workers=True, verbose=False)
    with fixed_threads(int(train["threads"])):
        model = build()
        if cube_side % model.net.divisor:
            raise ValueError(f"cube side {cube_side} is not a multiple of {model.net.divisor} ({network}.channels {settings['channels']})")
        devices, strategy = _parallelism({**train, "batch_size": settings["batch_size"]})
        loader = DataLoader(
            dataset,
            batch_size=int(settings["batch_size"]) // devices,
            shuffle=True,
            num_workers=int(train["num_workers"]),
            collate_fn=_already_batched,
            persistent_workers=int(train["num_workers"]) > 0,
        )
        epochs, step = fit_checkpointed(
            model,
            loader,
            devices=devices,
            strategy=strategy,
            epochs=int(settings["epochs"]),
            train=train,
            checkpoint_dir=checkpoint_dir,
            logger=logger,
            callbacks=callbacks,
            validate=False,
        )
        summary = summarise(model, epochs)
    write_training_summary(model, summary, checkpoint_dir=checkpoint_dir, logger=logger, step=step)
    return model


def vox_training_summary(
    model: VoxModel, cubes: np.ndarray, targets: np.ndarray, rotations: np.ndarray | None, *, epochs: int
) -> dict[str, Any]:
    """``task``, ``epochs``, ``train_frames``, ``train_mpjpe_mm`` (no augmentation, eval mode),
    ``train_mean_pose_mpjpe_mm`` (always answering the mean training pose) and, with rotations,
    ``train_angle_error_deg`` (mean over frames and joints)."""
    positions, estimated = predict_vox(model, cubes, progress=False)
    targets = np.asarray(targets, dtype=np.float64)
    summary: dict[str, Any] = {
        "task": "vox",
        "epochs": int(epochs),
        "train_frames": len(cubes),
        "train_mpjpe_mm": float(1000 * np.linalg.norm(positions - targets, axis=-1).mean()),
        "train_mean_pose_mpjpe_mm": float(1000 * np.linalg.norm(targets.mean(axis=0) - targets, axis=-1).mean()),
    }
    if rotations is not None and estimated is not None:
        from mvvbench.evaluation import joint_angle_error_deg

        summary["train_angle_error_deg"] = float(joint_angle_error_deg(np.asarray(rotations, dtype=np.float64), estimated).mean())
    return summary


def predict_vox(
    model: VoxModel,
    cubes: np.ndarray,
    *,
    centroids: np.ndarray | None = None,
    batch_size: int = 64,
    progress: bool = True,
    threads: int = 1,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Joint positions, and the rotation head's local rotations, of (N, 1, S, S, S) cubes (may be memory-mapped).

    On ``threads`` torch and BLAS threads (one by default): the 3D convolutions sum in an order that
    depends on the thread count, and an estimator must give back the figures its Table 2 cell tracked.

    Returns:
        positions (N, 21, 3) float64 metres: relative to each frame's centroid, or world positions
        when ``centroids`` (N, 3) world metres are given; rotations (N, 21, 4) float64 wxyz local
        rotations, or None without a rotation head (``mvvbench.models.vox.positions_to_rotations``
        turns the positions into rotations instead).
    """
    if cubes.ndim != 5 or cubes.shape[1] != 1:
        raise ValueError(f"expected cubes (N, 1, S, S, S), got {tuple(cubes.shape)}")
    if centroids is not None and np.shape(centroids) != (len(cubes), 3):
        raise ValueError(f"expected centroids ({len(cubes)}, 3), got {np.shape(centroids)}")
    was_training = model.training
    model.eval()
    positions, matrices = [], []
    try:
        with torch.inference_mode(), fixed_threads(threads):
            for start in tqdm(range(0, len(cubes), batch_size), desc="VOX positions", disable=not progress, leave=False):
                batch = torch.from_numpy(np.array(cubes[start : start + batch_size], dtype=np.float32)).to(model.device)
                p, r = model(batch)
                positions.append(p.double().cpu().numpy())
                if r is not None:
                    matrices.append(r.double().cpu().numpy())
    finally:
        model.train(was_training)
    out = np.concatenate(positions) if positions else np.zeros((0, NUM_JOINTS, 3))
    if centroids is not None:
        out = out + np.asarray(centroids, dtype=np.float64)[:, None, :]
    if not model.has_rotations:
        return out, None
    return out, matrix_to_quaternion(np.concatenate(matrices)) if matrices else np.zeros((0, NUM_JOINTS, 4))


def save_cube_network(model: L.LightningModule, path: Path | str) -> Path:
    """A cube network's (VOX's, VOX3D's) weights and hyperparameters, no optimiser state, to ``path``,
    tagged with its class name; :func:`load_cube_network` reads it."""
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


def load_cube_network(cls: type[L.LightningModule], path: Path | str, *, label: str, map_location: str | torch.device = "cpu") -> Any:
    """A ``cls`` from :func:`save_cube_network`'s file or a training checkpoint, in eval mode; a file of
    another network is refused (``label`` names the one expected)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such model file")
    kind = torch.load(path, map_location="cpu", weights_only=True).get("mvvbench_model")
    if kind != cls.__name__:
        raise ValueError(f"{path}: not a {label} checkpoint (model kind {kind!r})")
    return cls.load_from_checkpoint(path, map_location=map_location).eval()


def save_vox(model: VoxModel, path: Path | str) -> Path:
    """Weights and hyperparameters (no optimiser state) to ``path``; :func:`load_vox` reads it."""
    return save_cube_network(model, path)


def load_vox(path: Path | str, *, map_location: str | torch.device = "cpu") -> VoxModel:
    """A VoxModel from :func:`save_vox`'s file or a training checkpoint, in eval mode."""
    return load_cube_network(VoxModel, path, label="VOX", map_location=map_location)
