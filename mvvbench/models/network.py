"""What CNN1 and CNN2 share: descriptor network + head, input standardisation, DA, optimiser, RNG in checkpoints.

The descriptor network is the class ``model.network._target_`` names (``conf/model/*.yaml``),
built by :func:`build_network` with the node's other keys as its arguments. The shipped one is
the AlexNet trunk of sec. 3.2 (``mvvbench.models.trunk.AlexNetTrunk``); a network of another
family plugs in as one module holding an ``nn.Module`` class that honours this contract:

- ``Class(in_channels=K, representation=R, fc_width=D, **node)``: the node's keys are the
  family's own settings; K, R and D are the benchmark's, and the node must not set them. K:
  histogram shells (5). R: ``"spatial"``, histograms (K, N, N) of latitude rows (south to north)
  by longitude columns (column j at 2 pi j / N about +Z; the last axis wraps around), or
  ``"dft"``, (K, N, N // 2 + 1) magnitudes of each row's DFT over longitude (no longitude axis
  left). D: the width of both descriptor layers, ``model.fc`` (the FC column the tables sweep).
  The constructor initialises the weights, drawing from the global torch RNG (seeded per fit).
- ``layers(x)``: x (B, K, H, W) float32 histograms standardised per shell (mean 0, std 1 over
  the training frames: dimensionless) -> ``{"fc1": (B, D), "fc2": (B, D)}`` float32, the two
  descriptor layers (``descriptors.extract`` returns either; sec. 3.2.1 uses fc2).
- ``forward(x)``: ``layers(x)["fc2"]``, what the head reads.
- attributes ``in_channels`` and ``fc_width``: K and D as given (``inference`` checks inputs by K).

Everything else is this module's and the same for every family: the linear head (D -> 20 class
logits for CNN1; D -> 63 standardised coordinates that CNN2 turns into (B, 21, 3) joint positions
relative to the centroid, metres), the standardisation, augmentation, losses and optimiser.

Inputs are standardised per shell with statistics of the training set, held as buffers so
that a loaded checkpoint standardises exactly as training did. Augmentation runs inside
``training_step`` on the batch's device, so validation, prediction and descriptor
extraction never see it.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from typing import Any

import lightning as L
import numpy as np
import torch
from torch import nn

from mvvbench.models.augment import Augmentation, Representation
from mvvbench.models.trunk import DESCRIPTOR_LAYERS

OPTIMIZERS = ("sgd", "adamw")
SCHEDULERS = ("none", "cosine")
# The ``train`` settings the network takes, as its keyword arguments of the same names.
OPTIMISER_SETTINGS = ("optimizer", "lr", "momentum", "weight_decay", "scheduler", "warmup_epochs")
# The descriptor network's arguments that the benchmark gives (the module docstring), not its node.
BENCHMARK_ARGUMENTS = ("in_channels", "representation", "fc_width")


def build_network(node: Mapping[str, Any], *, in_channels: int, representation: Representation, fc_width: int) -> nn.Module:
    """The descriptor network ``node`` = ``{_target_: CLASS, <its arguments>}`` describes (module docstring)."""
    from hydra.utils import instantiate

    if not isinstance(node, Mapping) or not isinstance(node.get("_target_"), str):
        raise ValueError(f"model.network must be a node {{_target_: <network class>, <its arguments>}}, got {node!r}")
    given = sorted(set(node) & set(BENCHMARK_ARGUMENTS))
    if given:
        raise ValueError(f"model.network sets {given}: the benchmark gives those ({', '.join(BENCHMARK_ARGUMENTS)})")
    network = instantiate(dict(node), in_channels=in_channels, representation=representation, fc_width=fc_width, _convert_="all")
    if not isinstance(network, nn.Module) or not callable(getattr(network, "layers", None)):
        raise ValueError(f"model.network._target_ {node['_target_']!r} built a {type(network).__name__}, not an nn.Module with layers()")
    kept = (getattr(network, "in_channels", None), getattr(network, "fc_width", None))
    if kept != (in_channels, fc_width):
        raise ValueError(
            f"model.network._target_ {node['_target_']!r} keeps (in_channels, fc_width) = {kept}, not the {(in_channels, fc_width)} it was given"
        )
    return network


class HistogramNetwork(L.LightningModule):
    """A descriptor network (``build_network``) followed by a linear head of ``out_features`` outputs.

    Every argument is required: the values are the config's (``conf/model/``, ``conf/augment/``,
    ``conf/train/``; ``mvvbench.models.train.network_kwargs`` gathers them).

    Args:
        out_features: head outputs (20 classes for CNN1, 63 coordinates for CNN2).
        descriptor_network: the ``model.network`` node, ``{_target_: CLASS, <its arguments>}`` (not
            ``network``: that is the name under which CNN1 and CNN2 pass these arguments on).
        in_channels, representation: the training histograms' shells and kind (module docstring).
        fc_width: the width of the descriptor layers, the head's input (``model.fc``).
        augment: the ``augment`` node, ``Augmentation``'s fields (``none`` | ``da1`` | ``da2`` and DA2's parameters).
        optimizer: ``sgd`` (momentum) | ``adamw``; lr, momentum, weight_decay its settings.
        scheduler: ``none`` | ``cosine`` (cosine decay of lr to 0 over the run, stepped per batch).
        warmup_epochs: linear ramp of lr from ``lr / steps`` to ``lr`` over this many epochs
            (fractions allowed) before the schedule starts; 0: none.
    """

    def __init__(
        self,
        out_features: int,
        *,
        descriptor_network: Mapping[str, Any],
        in_channels: int,
        representation: Representation,
        fc_width: int,
        augment: Mapping[str, Any],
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
        self.trunk = build_network(descriptor_network, in_channels=in_channels, representation=representation, fc_width=fc_width)
        self.head = nn.Linear(fc_width, out_features)
        nn.init.normal_(self.head.weight, std=0.01)  # outputs start near zero: uniform softmax, zero offsets
        nn.init.zeros_(self.head.bias)
        self.augmentation = Augmentation(**augment)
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
        """Activations (B, fc_width) of descriptor layer ``layer`` (``fc1`` | ``fc2``) for raw (B, C, H, W) histograms."""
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
