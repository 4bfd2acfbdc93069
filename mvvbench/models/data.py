"""Training data for CNN1/CNN2: frames of spherical histograms with labels, splits, loaders.

A ``HistogramSet`` is a selection of frames over arrays that may be memory-mapped (a
``mvvbench.volume.features.FeatureSet``'s) or plain numpy arrays; selecting frames never
copies the histograms, and loaders read one sorted block per batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

Task = Literal["classification", "regression"]


@dataclass(frozen=True)
class HistogramSet:
    """Frames of histograms and their labels (the arrays of the FeatureSet contract).

    Attributes:
        histograms: (F, C, H, W) float32, shells x latitude x longitude (or DFT frequency).
        pose_class: (F,) int class index, -1 where a frame has none; None if unknown.
        centroids: (F, 3) world metres, the histograms' centre; None if unknown.
        joint_positions: (F, 21, 3) world metres; None if unknown.
        performer, sequence: (F,) str; None if unknown.
        frames: (M,) int64 indices of the selected frames into the arrays above.
        source: where the arrays came from (for error messages).
    """

    histograms: np.ndarray
    pose_class: np.ndarray | None = None
    centroids: np.ndarray | None = None
    joint_positions: np.ndarray | None = None
    performer: np.ndarray | None = None
    sequence: np.ndarray | None = None
    frames: np.ndarray = field(default=None)  # type: ignore[assignment]
    source: str = "arrays"

    def __post_init__(self) -> None:
        if self.histograms.ndim != 4:
            raise ValueError(f"{self.source}: expected histograms (F, C, H, W), got {self.histograms.shape}")
        F = self.histograms.shape[0]
        expected = {"pose_class": (F,), "centroids": (F, 3), "joint_positions": (F, 21, 3), "performer": (F,), "sequence": (F,)}
        for name, shape in expected.items():
            value = getattr(self, name)
            if value is not None and np.shape(value) != shape:
                raise ValueError(f"{self.source}: expected {name} of shape {shape}, got {np.shape(value)}")
        frames = np.arange(F) if self.frames is None else np.asarray(self.frames, dtype=np.int64)
        if frames.size and (frames.min() < 0 or frames.max() >= F):
            raise ValueError(f"{self.source}: frame indices outside [0, {F})")
        object.__setattr__(self, "frames", frames)

    @classmethod
    def from_features(cls, features: Any, source: str | None = None) -> HistogramSet:
        """All frames of a ``FeatureSet`` (or anything with its array attributes)."""
        arrays = {name: getattr(features, name, None) for name in ("pose_class", "centroids", "joint_positions", "performer", "sequence")}
        return cls(features.histograms, **arrays, source=source or str(getattr(features, "path", "FeatureSet")))

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def histogram_shape(self) -> tuple[int, int, int]:
        """(C, H, W) of one frame."""
        return tuple(self.histograms.shape[1:])  # type: ignore[return-value]

    def subset(self, mask_or_indices: np.ndarray) -> HistogramSet:
        """The selected frames (a boolean mask or positions within this set)."""
        selector = np.asarray(mask_or_indices)
        return replace(self, frames=self.frames[selector])

    def labelled(self) -> HistogramSet:
        """The frames that have a pose class (``pose_class >= 0``)."""
        return self.subset(self.require("pose_class")[self.frames] >= 0)

    def require(self, name: str) -> np.ndarray:
        """The array ``name`` over all frames; a clear error if these features lack it."""
        value = getattr(self, name)
        if value is None:
            raise ValueError(f"{self.source}: this task needs {name!r}, which these features lack")
        return value

    def read_histograms(self, positions: np.ndarray) -> np.ndarray:
        """(B, C, H, W) float32 histograms of ``self.frames[positions]``, read in that order."""
        return np.ascontiguousarray(self.histograms[self.frames[positions]], dtype=np.float32)

    def classes(self, positions: np.ndarray) -> np.ndarray:
        """(B,) int64 pose classes."""
        return np.asarray(self.require("pose_class")[self.frames[positions]], dtype=np.int64)

    def relative_positions(self, positions: np.ndarray) -> np.ndarray:
        """(B, 21, 3) float32 joint positions relative to the frame's centroid, metres (world axes)."""
        frames = self.frames[positions]
        joints = np.asarray(self.require("joint_positions")[frames], dtype=np.float64)
        centroids = np.asarray(self.require("centroids")[frames], dtype=np.float64)
        return (joints - centroids[:, None, :]).astype(np.float32)


def split_by(
    data: HistogramSet, field_name: Literal["performer", "sequence"], test: Sequence[str] | int
) -> tuple[HistogramSet, HistogramSet]:
    """Split frames into (train, test) by performer or by sequence.

    Args:
        data: the frames to split.
        field_name: ``"performer"`` (ROM) or ``"sequence"`` (Ballet).
        test: the names held out for testing, or a count: the last ``test`` names in sorted order.

    Returns:
        (train, test) sets; no name appears in both.
    """
    is_test = held_out_mask(data.require(field_name)[data.frames], test, field_name=field_name, source=data.source)
    return data.subset(~is_test), data.subset(is_test)


def held_out_mask(labels: np.ndarray, test: Sequence[str] | int, *, field_name: str, source: str) -> np.ndarray:
    """(F,) bool: the frames whose ``labels`` (performer or sequence names) are held out by ``test``
    (names, or a count: the last ``test`` names in sorted order); ``source`` names the arrays in errors."""
    values = np.asarray(labels).astype(str)
    names = sorted(set(values.tolist()))
    if isinstance(test, int):
        if not 0 < test < len(names):
            raise ValueError(f"{source}: cannot hold out {test} of {len(names)} {field_name}s {names}")
        held_out = names[-test:]
    else:
        held_out = [str(t) for t in test]
        unknown = sorted(set(held_out) - set(names))
        if unknown:
            raise ValueError(f"{source}: unknown {field_name}s {unknown}; have {names}")
    return np.isin(values, held_out)


def held_out_names(names: Sequence[str], fold: int | str, folds: int, paper_count: int) -> list[str]:
    """The names a fold holds out for testing.

    Args:
        names: every performer (ROM) or sequence (Ballet) name.
        fold: ``"paper"`` (the paper's single split: the last ``paper_count`` names in sorted
            order) or a fold number in ``[0, folds)``: the names, sorted, cut into ``folds``
            contiguous groups of near-equal size, and group ``fold`` held out.
        folds: k of k-fold cross-validation (``len(names)``: leave one out).
        paper_count: how many names the paper's split holds out.
    """
    ordered = sorted(set(map(str, names)))
    if str(fold) == "paper":
        if not 0 < paper_count < len(ordered):
            raise ValueError(f"cannot hold out {paper_count} of {len(ordered)} names {ordered}")
        return ordered[-paper_count:]
    if not 2 <= folds <= len(ordered):
        raise ValueError(f"{folds} folds need between 2 and {len(ordered)} names, have {ordered}")
    index = int(fold)
    if not 0 <= index < folds:
        raise ValueError(f"fold must be 'paper' or in [0, {folds}), got {fold!r}")
    return [str(n) for n in np.array_split(np.array(ordered), folds)[index]]


def split_by_performer(data: HistogramSet, test_performers: Sequence[str] | int) -> tuple[HistogramSet, HistogramSet]:
    """ROM split: (train, test) with ``test_performers`` (names, or a count) held out."""
    return split_by(data, "performer", test_performers)


def split_by_sequence(data: HistogramSet, test_sequences: Sequence[str] | int) -> tuple[HistogramSet, HistogramSet]:
    """Ballet split: (train, test) with ``test_sequences`` (names, or a count) held out."""
    return split_by(data, "sequence", test_sequences)


def shell_statistics(data: HistogramSet, max_frames: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Per-shell mean and standard deviation over (at most ``max_frames`` evenly spaced) frames.

    Returns:
        mean (C,) and std (C,) float32; a constant shell gets std 1 (so it standardises to 0).
    """
    if len(data) == 0:
        raise ValueError(f"{data.source}: no frames to compute input statistics from")
    positions = np.unique(np.linspace(0, len(data) - 1, min(max_frames, len(data))).round().astype(np.int64))
    total = np.zeros(data.histogram_shape[0])
    total_sq = np.zeros_like(total)
    count = 0
    for start in range(0, len(positions), 256):
        block = data.read_histograms(positions[start : start + 256]).astype(np.float64)
        total += block.sum(axis=(0, 2, 3))
        total_sq += (block**2).sum(axis=(0, 2, 3))
        count += block.shape[0] * block.shape[2] * block.shape[3]
    mean = total / count
    std = np.sqrt(np.maximum(total_sq / count - mean**2, 0.0))
    std[std < 1e-12] = 1.0
    return mean.astype(np.float32), std.astype(np.float32)


class HistogramDataset(Dataset):
    """Batches of (histograms, target) tensors from a ``HistogramSet``.

    Targets: ``classification`` -> (B,) int64 pose classes; ``regression`` -> (B, 21, 3)
    float32 joint positions relative to the centroid, metres. ``__getitems__`` reads a whole
    batch with one sorted indexing of the (memory-mapped) arrays.
    """

    def __init__(self, data: HistogramSet, task: Task) -> None:
        if task not in ("classification", "regression"):
            raise ValueError(f"unknown task {task!r}; expected classification or regression")
        self.data, self.task = data, task
        for name in ("pose_class",) if task == "classification" else ("joint_positions", "centroids"):
            data.require(name)

    def __len__(self) -> int:
        return len(self.data)

    def __getitems__(self, indices: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
        positions = np.sort(np.asarray(indices, dtype=np.int64))
        x = torch.from_numpy(self.data.read_histograms(positions))
        if self.task == "classification":
            return x, torch.from_numpy(self.data.classes(positions))
        return x, torch.from_numpy(self.data.relative_positions(positions))

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        x, y = self.__getitems__([index])
        return x[0], y[0]


def _already_batched(batch: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    return batch


def make_loader(data: HistogramSet, task: Task, *, batch_size: int, shuffle: bool, num_workers: int = 0) -> DataLoader:
    """A loader of (histograms (B, C, H, W) float32, targets) batches; shuffling uses torch's RNG."""
    if batch_size < 1:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    return DataLoader(
        HistogramDataset(data, task),
        batch_size=batch_size,
        shuffle=shuffle,
        num_workers=num_workers,
        collate_fn=_already_batched,
        persistent_workers=num_workers > 0,
    )


class HistogramDataModule(L.LightningDataModule):
    """Train and (optional) validation loaders over ``HistogramSet``s.

    Args:
        train, val: the frames (val may be None: no validation).
        task: ``classification`` (CNN1) or ``regression`` (CNN2).
        batch_size: frames per batch (the paper: 200).
        num_workers: loader processes; 0 (the default) loads in the training process, which
            is what the joblib launcher needs.
    """

    def __init__(self, train: HistogramSet, val: HistogramSet | None, *, task: Task, batch_size: int, num_workers: int = 0) -> None:
        super().__init__()
        if len(train) == 0:
            raise ValueError(f"{train.source}: the training set is empty")
        self.train, self.val, self.task = train, val, task
        self.batch_size, self.num_workers = batch_size, num_workers

    def train_dataloader(self) -> DataLoader:
        return make_loader(self.train, self.task, batch_size=self.batch_size, shuffle=True, num_workers=self.num_workers)

    def val_dataloader(self) -> DataLoader | list:
        if self.val is None or len(self.val) == 0:
            return []
        return make_loader(self.val, self.task, batch_size=self.batch_size, shuffle=False, num_workers=self.num_workers)
