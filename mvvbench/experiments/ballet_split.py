"""Table 2's split of the Ballet frames, shared by its stages and the estimator it logs.

Frames are split by sequence name; the rotations an estimator is fitted to lose the root's yaw
when the yaw is estimated from the histogram (a rotation-invariant descriptor cannot predict it).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


def split_frames(features: Any, split: Mapping[str, Any], source: str) -> tuple[np.ndarray, np.ndarray]:
    """(train frames, test frames) of ``split``: ``test_sequences`` (names) held out, and every
    ``train_stride``-th training frame kept (1: all; the learning curve trains on fewer). Train frames
    ascending, test frames in capture order (sequence, frame)."""
    from mvvbench.models.data import held_out_mask

    stride = int(split["train_stride"])
    if stride < 1:
        raise ValueError(f"experiment.ballet_train_stride must be >= 1, got {stride}")
    sequence = np.asarray(features.sequence)
    is_test = held_out_mask(sequence, list(split["test_sequences"]), field_name="sequence", source=source)
    train, test = np.flatnonzero(~is_test), np.flatnonzero(is_test)
    order = np.lexsort((np.asarray(features.frame_index)[test], sequence[test]))
    return train[::stride], test[order]


def fitting_rotations(rotations: np.ndarray, yaw: str) -> np.ndarray:
    """Training rotations an estimator is fitted on: with an estimated yaw, the root's yaw is taken out
    (a rotation-invariant descriptor cannot predict it; the facing stage supplies it)."""
    from mvvbench.embeddings.yaw import facing_free

    return facing_free(rotations) if yaw == "histogram_shift" else rotations
