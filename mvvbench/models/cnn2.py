"""CNN2 (sec. 3.3.4): CNN1's network with a 63-output head regressing 21 joint positions."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from mvvbench.models.cnn1 import CNN1
from mvvbench.models.network import HistogramNetwork
from mvvbench.models.trunk import AlexNetTrunk
from mvvbench.skeleton.joints import NUM_JOINTS


class CNN2(HistogramNetwork):
    """Regression of joint positions relative to the histogram's centroid, Euclidean (MSE) loss.

    Targets and outputs: (B, 21, 3) float32, metres, world axes, origin at the centroid. DA1's
    longitude roll rotates the targets about +Z by the same angle (``augment.longitude_roll``).

    The head regresses standardised targets, ``(positions - target_offset) / target_scale``
    (buffers set from the training targets by ``set_target_statistics``), and ``forward``
    undoes it; the loss is minimised in those units. Raw metres (coordinates of ~0.5 m, a
    loss of ~1e-2 m^2) left the network near the mean pose.

    Logged per epoch: ``train/loss`` and ``train/mpjpe_mm`` (means over the epoch's augmented
    batches, dropout on), and with a validation set ``train/val_loss`` and ``train/val_mpjpe_mm``
    (no augmentation, eval mode); loss is the mean squared error over the 63 coordinates in
    m^2 (the optimiser minimises it divided by ``target_scale**2``), MPJPE the mean per-joint
    Euclidean error, mm.
    """

    def __init__(self, num_joints: int = NUM_JOINTS, **network: Any) -> None:
        super().__init__(3 * num_joints, **network)
        self.save_hyperparameters(logger=False)
        self.num_joints = num_joints
        self.register_buffer("target_offset", torch.zeros(num_joints, 3))
        self.register_buffer("target_scale", torch.ones(()))

    def set_target_statistics(self, positions: np.ndarray | torch.Tensor) -> None:
        """Standardise the targets with statistics of the training positions.

        Args:
            positions: (F, 21, 3) joint positions relative to the centroid, metres.

        The offset is the mean height of each joint (x and y offsets 0: DA1 turns the performer
        about the vertical through the centroid, so only heights have a mean that survives it);
        the scale is the RMS of the offset positions over every coordinate, metres.
        """
        positions = torch.as_tensor(positions, dtype=torch.float64)
        if positions.ndim != 3 or positions.shape[1:] != (self.num_joints, 3) or len(positions) == 0:
            raise ValueError(f"expected positions (F, {self.num_joints}, 3) with F > 0, got {tuple(positions.shape)}")
        offset = torch.zeros(self.num_joints, 3, dtype=torch.float64)
        offset[:, 2] = positions[..., 2].mean(dim=0)
        scale = (positions - offset).pow(2).mean().sqrt().clamp_min(1e-6)
        self.target_offset.copy_(offset)
        self.target_scale.copy_(scale)

    def forward(self, histograms: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) raw histograms -> (B, 21, 3) positions relative to the centroid, metres."""
        return self._positions(self.head(self.trunk(self.standardise(histograms))))

    def _positions(self, head_outputs: torch.Tensor) -> torch.Tensor:
        return head_outputs.reshape(-1, self.num_joints, 3) * self.target_scale + self.target_offset

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        super().on_load_checkpoint(checkpoint)
        # Checkpoints from before target standardisation regressed raw metres: offset 0, scale 1.
        state = checkpoint.get("state_dict", {})
        state.setdefault("target_offset", torch.zeros(self.num_joints, 3))
        state.setdefault("target_scale", torch.ones(()))

    def init_from(self, cnn1: CNN1) -> None:
        """Copy CNN1's trunk (conv and FC layers) and its input standardisation; the head stays new."""

        def shape(trunk: AlexNetTrunk) -> str:
            return (
                f"{trunk.arch}, fc {trunk.fc_width}, widths {list(trunk.spec.conv_widths)}, {trunk.in_channels} "
                f"shells, {trunk.norm}, {trunk.longitude_padding} padding"
            )

        if shape(self.trunk) != shape(cnn1.trunk):
            raise ValueError(f"cannot initialise CNN2 ({shape(self.trunk)}) from CNN1 ({shape(cnn1.trunk)})")
        self.trunk.load_state_dict(cnn1.trunk.state_dict())
        self.set_input_statistics(cnn1.input_mean, cnn1.input_std)

    def _step(self, batch: tuple[torch.Tensor, torch.Tensor], stage: str) -> torch.Tensor:
        histograms, positions = batch
        x = self.standardise(histograms)
        if stage == "train":
            x, positions = self.augmentation(x, positions)
        estimate = self._positions(self.head(self.trunk(x)))
        loss = F.mse_loss(estimate, positions)
        mpjpe_mm = 1000.0 * torch.linalg.vector_norm(estimate - positions, dim=-1).mean()
        n, prefix = positions.shape[0], "train/" if stage == "train" else "train/val_"
        self.log(f"{prefix}loss", loss, on_step=False, on_epoch=True, batch_size=n)
        self.log(f"{prefix}mpjpe_mm", mpjpe_mm, on_step=False, on_epoch=True, batch_size=n)
        return loss / self.target_scale**2

    def training_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> None:
        self._step(batch, "val")
