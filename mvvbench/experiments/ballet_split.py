"""Table 2's split of the Ballet frames, shared by its stages and the estimator it logs.

Frames are split by sequence name; the rotations an estimator is fitted to lose the root's yaw
when the yaw is estimated from the histogram (a rotation-invariant descriptor cannot predict it).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def split_frames(features: Any, test_sequences: list[str], source: str) -> tuple[np.ndarray, np.ndarray]:
    """(train frames, test frames) by sequence name; test frames in capture order (sequence, frame)."""
    from mvvbench.models.data import HistogramSet, split_by_sequence

    data = HistogramSet.from_features(features, source=source)
    train, test = split_by_sequence(data, test_sequences)
    order = np.lexsort((np.asarray(features.frame_index)[test.frames], np.asarray(features.sequence)[test.frames]))
    return np.sort(train.frames), test.frames[order]


def fitting_rotations(rotations: np.ndarray, yaw: str) -> np.ndarray:
    """Training rotations an estimator is fitted on: with an estimated yaw, the root's yaw is taken out
    (a rotation-invariant descriptor cannot predict it; the facing stage supplies it)."""
    from mvvbench.embeddings.yaw import facing_free

    return facing_free(rotations) if yaw == "histogram_shift" else rotations
