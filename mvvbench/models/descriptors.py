"""The pose descriptor (sec. 3.2.1): activations of one of CNN1's descriptor layers (``fc1``, ``fc2``:
the fully connected layers of the AlexNet trunk, or those of any ``model.network``, ``mvvbench.models.network``)."""

from __future__ import annotations

import numpy as np
import torch

from mvvbench.models.inference import map_batches
from mvvbench.models.network import HistogramNetwork
from mvvbench.models.trunk import DESCRIPTOR_LAYERS


def extract(
    model: HistogramNetwork,
    histograms: np.ndarray | torch.Tensor,
    layer: str | None = None,
    *,
    batch_size: int = 256,
    progress: bool = True,
) -> np.ndarray:
    """Descriptors of raw histograms, without augmentation or dropout.

    Args:
        model: a trained CNN1 (or CNN2: same descriptor network).
        histograms: (N, C, H, W) float32 raw histograms, may be memory-mapped.
        layer: ``fc1`` or ``fc2`` (the AlexNet trunk's: after ReLU); None: the model's
            ``descriptor_layer`` (``fc2`` unless configured otherwise).
        batch_size: frames per forward pass.

    Returns:
        (N, fc_width) float32.
    """
    layer = layer or getattr(model, "descriptor_layer", "fc2")
    if layer not in DESCRIPTOR_LAYERS:
        raise ValueError(f"unknown descriptor layer {layer!r}; expected one of {DESCRIPTOR_LAYERS}")
    return map_batches(
        model,
        histograms,
        lambda x: model.layer_activations(x, layer),
        batch_size=batch_size,
        progress=progress,
        desc=f"descriptors ({layer})",
    )
