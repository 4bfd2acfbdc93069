"""Batched, augmentation-free inference of CNN1/CNN2 over many histograms, on the model's device."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from tqdm.auto import tqdm

from mvvbench.models.cnn1 import CNN1
from mvvbench.models.cnn2 import CNN2
from mvvbench.models.network import HistogramNetwork


def map_batches(
    model: HistogramNetwork,
    histograms: np.ndarray | torch.Tensor,
    fn: Callable[[torch.Tensor], torch.Tensor],
    *,
    batch_size: int = 256,
    progress: bool = True,
    desc: str = "inference",
) -> np.ndarray:
    """Apply ``fn`` (raw histograms (B, C, H, W) on the model's device -> (B, ...)) in eval mode.

    ``histograms`` (N, C, H, W) float32 may be memory-mapped; batches are read one at a time.
    Returns the concatenated (N, ...) float32 results on the CPU. The model's train/eval mode
    is restored afterwards.
    """
    if histograms.ndim != 4 or histograms.shape[1] != model.trunk.in_channels:
        raise ValueError(f"expected histograms (N, {model.trunk.in_channels}, H, W), got {tuple(histograms.shape)}")
    if batch_size < 1:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    was_training = model.training
    model.eval()
    outputs = []
    try:
        with torch.inference_mode():
            for start in tqdm(range(0, len(histograms), batch_size), desc=desc, disable=not progress, leave=False):
                # A copy: memory-mapped features are read-only, and torch wants a writable array.
                batch = torch.from_numpy(np.array(histograms[start : start + batch_size], dtype=np.float32))
                outputs.append(fn(batch.to(model.device)).float().cpu())
    finally:
        model.train(was_training)
    if not outputs:
        return np.zeros((0, *_output_shape(model, fn, histograms)), dtype=np.float32)
    return torch.cat(outputs).numpy()


def _output_shape(
    model: HistogramNetwork, fn: Callable[[torch.Tensor], torch.Tensor], histograms: np.ndarray | torch.Tensor
) -> tuple[int, ...]:
    """The per-sample output shape of ``fn``, from one zero histogram (for an empty input)."""
    probe = torch.zeros((1, *histograms.shape[1:]), device=model.device)
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            return tuple(fn(probe).shape[1:])
    finally:
        model.train(was_training)


def predict_class_scores(model: CNN1, histograms: np.ndarray | torch.Tensor, *, batch_size: int = 256, progress: bool = True) -> np.ndarray:
    """Softmax class probabilities (N, num_classes) float32 of CNN1 for raw histograms (N, C, H, W)."""
    return map_batches(
        model, histograms, lambda x: torch.softmax(model(x), dim=1), batch_size=batch_size, progress=progress, desc="CNN1 scores"
    )


def predict_positions(
    model: CNN2, histograms: np.ndarray | torch.Tensor, *, centroids: np.ndarray | None = None, batch_size: int = 256, progress: bool = True
) -> np.ndarray:
    """Joint positions (N, 21, 3) float32 in metres from CNN2.

    Without ``centroids`` the positions are relative to each frame's centroid (world axes);
    with ``centroids`` (N, 3) world metres they are world positions.
    """
    relative = map_batches(model, histograms, model, batch_size=batch_size, progress=progress, desc="CNN2 positions")
    if centroids is None:
        return relative
    centroids = np.asarray(centroids, dtype=np.float32)
    if centroids.shape != (len(relative), 3):
        raise ValueError(f"expected centroids ({len(relative)}, 3), got {centroids.shape}")
    return relative + centroids[:, None, :]
