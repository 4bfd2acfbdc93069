"""What CNN1 and CNN2 share: trunk + head, input standardisation, DA, optimiser, RNG in checkpoints.

Inputs are standardised per shell with statistics of the training set, held as buffers so
that a loaded checkpoint standardises exactly as training did. Augmentation runs inside
``training_step`` on the batch's device, so validation, prediction and descriptor
extraction never see it.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from typing import Any

import lightning as L
import numpy as np
import torch
from torch import nn

from mvvbench.models.augment import Augmentation
from mvvbench.models.trunk import DESCRIPTOR_LAYERS, AlexNetTrunk

OPTIMIZERS = ("sgd", "adamw")
SCHEDULERS = ("none", "cosine")


class HistogramNetwork(L.LightningModule):
    """``AlexNetTrunk`` followed by a linear head of ``out_features`` outputs.

    Every argument is required: the values are the config's (``conf/train/``, ``conf/model/``,
    ``conf/augment/``; ``mvvbench.models.train.network_kwargs`` maps them).

    Args:
        out_features: head outputs (20 classes for CNN1, 63 coordinates for CNN2).
        in_channels, arch, fc_width, conv_widths, dropout, norm, longitude_padding: the trunk
            (``AlexNetTrunk``).
        augment: ``none`` | ``da1`` | ``da2``; noise_std, blur_sigma_min_deg, blur_sigma_max_deg
            parametrise DA2 (see ``Augmentation``).
        optimizer: ``sgd`` (momentum) | ``adamw``; lr, momentum, weight_decay its settings.
        scheduler: ``none`` | ``cosine`` (cosine decay of lr to 0 over the run, stepped per batch).
        warmup_epochs: linear ramp of lr from ``lr / steps`` to ``lr`` over this many epochs
            (fractions allowed) before the schedule starts; 0: none.
    """

    def __init__(
        self,
        out_features: int,
        *,
        in_channels: int,
        arch: str,
        fc_width: int,
        conv_widths: Sequence[int] | None,
        dropout: float,
        norm: str,
        longitude_padding: str,
        augment: str,
        noise_std: float,
        blur_sigma_min_deg: float,
        blur_sigma_max_deg: float,
        optimizer: str,
        lr: float,
        momentum: float,
        weight_decay: float,
        scheduler: str,
        warmup_epochs: float,
    ) -> None:
        super().__init__()
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {optimizer!r}; expected one of {OPTIMIZERS}")
        if scheduler not in SCHEDULERS:
            raise ValueError(f"unknown scheduler {scheduler!r}; expected one of {SCHEDULERS}")
        if warmup_epochs < 0:
            raise ValueError(f"warmup_epochs must be >= 0, got {warmup_epochs}")
        self.trunk = AlexNetTrunk(
            in_channels, arch, fc_width, conv_widths=conv_widths, dropout=dropout, norm=norm, longitude_padding=longitude_padding
        )
        self.head = nn.Linear(fc_width, out_features)
        nn.init.normal_(self.head.weight, std=0.01)  # outputs start near zero: uniform softmax, zero offsets
        nn.init.zeros_(self.head.bias)
        self.augmentation = Augmentation(augment, noise_std, blur_sigma_min_deg, blur_sigma_max_deg)  # type: ignore[arg-type]
        # Kept here, not read from hparams: subclasses save only the arguments they were given.
        self.optimizer_name, self.lr, self.momentum, self.weight_decay = optimizer, lr, momentum, weight_decay
        self.scheduler_name, self.warmup_epochs = scheduler, warmup_epochs
        self.register_buffer("input_mean", torch.zeros(in_channels))
        self.register_buffer("input_std", torch.ones(in_channels))

    def set_input_statistics(self, mean: np.ndarray | torch.Tensor, std: np.ndarray | torch.Tensor) -> None:
        """Per-shell mean and std (C,) of the raw training histograms."""
        mean, std = torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)
        if mean.shape != self.input_mean.shape or std.shape != self.input_std.shape or (std <= 0).any():
            raise ValueError(
                f"expected mean and positive std of shape {tuple(self.input_mean.shape)}, got {tuple(mean.shape)}, {tuple(std.shape)}"
            )
        self.input_mean.copy_(mean)
        self.input_std.copy_(std)

    def standardise(self, histograms: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) raw histograms -> per-shell standardised, same shape."""
        return (histograms - self.input_mean[:, None, None]) / self.input_std[:, None, None]

    def layer_activations(self, histograms: torch.Tensor, layer: str) -> torch.Tensor:
        """Activations (B, fc_width) of ``layer`` (``fc1`` | ``fc2``, after ReLU) for raw histograms."""
        if layer not in DESCRIPTOR_LAYERS:
            raise ValueError(f"unknown descriptor layer {layer!r}; expected one of {DESCRIPTOR_LAYERS}")
        return self.trunk.layers(self.standardise(histograms))[layer]

    def forward(self, histograms: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) raw histograms -> (B, out_features) head outputs (no augmentation)."""
        return self.head(self.trunk(self.standardise(histograms)))

    def configure_optimizers(self) -> Any:
        if self.optimizer_name == "sgd":
            opt = torch.optim.SGD(self.parameters(), lr=self.lr, momentum=self.momentum, weight_decay=self.weight_decay)
        else:
            opt = torch.optim.AdamW(self.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        if self.scheduler_name == "none" and self.warmup_epochs == 0:
            return opt
        total = max(1, int(self.trainer.estimated_stepping_batches))
        warmup = min(total, round(self.warmup_epochs * total / max(1, int(self.trainer.max_epochs or 1))))
        cosine = self.scheduler_name == "cosine"

        def factor(step: int) -> float:
            if step < warmup:
                return (step + 1) / warmup
            if not cosine:
                return 1.0
            return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total - warmup))))

        schedule = torch.optim.lr_scheduler.LambdaLR(opt, factor)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    # Lightning does not keep RNG states in checkpoints; keeping them makes a resumed run
    # draw the same shuffles, dropout masks and augmentations as an uninterrupted one.
    # Stored as tensors and builtins so that checkpoints load with torch.load(weights_only=True).
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        _, keys, pos, has_gauss, cached_gaussian = np.random.get_state()
        checkpoint["mvvbench_model"] = type(self).__name__
        checkpoint["mvvbench_rng"] = {
            "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "numpy": (torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached_gaussian)),
            "python": random.getstate(),
        }

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        state = checkpoint.get("mvvbench_rng")
        if state is None:
            return
        torch.set_rng_state(state["torch"])
        if state["cuda"] and torch.cuda.is_available() and len(state["cuda"]) == torch.cuda.device_count():
            torch.cuda.set_rng_state_all(state["cuda"])
        keys, pos, has_gauss, cached_gaussian = state["numpy"]
        np.random.set_state(("MT19937", keys.numpy().astype(np.uint32), pos, has_gauss, cached_gaussian))
        random.setstate(state["python"])
