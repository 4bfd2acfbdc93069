"""CNN1 (sec. 3.2): the 20-way pose classifier whose FC activations are the pose descriptor."""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F

from mvvbench.models.network import HistogramNetwork
from mvvbench.models.trunk import DESCRIPTOR_LAYERS


class CNN1(HistogramNetwork):
    """Softmax classifier over spatial or DFT histograms.

    Args:
        num_classes: pose classes (20 in the ROM dataset).
        descriptor_layer: the FC layer whose activations ``descriptors.extract`` returns by
            default (``fc2``, as sec. 3.2.1 truncates the network; ``fc1`` is the other reading).
        **network: see ``HistogramNetwork`` (trunk, augmentation, optimiser).

    Logged per epoch (cross entropy in nats, accuracy in [0, 1]): ``train/loss`` and
    ``train/accuracy`` (means over the epoch's augmented batches, dropout on), and with a
    validation set ``train/val_loss`` and ``train/val_accuracy`` (no augmentation, eval mode).
    """

    def __init__(self, num_classes: int, *, descriptor_layer: str, **network: Any) -> None:
        if descriptor_layer not in DESCRIPTOR_LAYERS:
            raise ValueError(f"unknown descriptor layer {descriptor_layer!r}; expected one of {DESCRIPTOR_LAYERS}")
        super().__init__(num_classes, **network)
        self.save_hyperparameters(logger=False)
        self.num_classes, self.descriptor_layer = num_classes, descriptor_layer

    def _step(self, batch: tuple[torch.Tensor, torch.Tensor], stage: str) -> torch.Tensor:
        histograms, classes = batch
        x = self.standardise(histograms)
        if stage == "train":
            x, _ = self.augmentation(x)
        logits = self.head(self.trunk(x))
        loss = F.cross_entropy(logits, classes)
        accuracy = (logits.argmax(dim=1) == classes).float().mean()
        n, prefix = classes.shape[0], "train/" if stage == "train" else "train/val_"
        self.log(f"{prefix}loss", loss, on_step=False, on_epoch=True, batch_size=n)
        self.log(f"{prefix}accuracy", accuracy, on_step=False, on_epoch=True, batch_size=n)
        return loss

    def training_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> None:
        self._step(batch, "val")
