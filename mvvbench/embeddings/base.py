"""The embedding protocol (sec. 3.3): a learned map from CNN1 descriptors to 21 joint rotations.

Every embedding is fitted on training pairs ``c_i -> q_i`` and maps new descriptors to local
joint rotations: unit quaternions, wxyz, one per joint of ``mvvbench.skeleton.joints``.
Embeddings and the SVM are scikit-learn estimators: ``__init__`` stores its arguments,
``fit`` validates them and sets the fitted attributes (names ending in ``_``), and ``predict``
before ``fit`` raises scikit-learn's ``NotFittedError`` (a ``ValueError`` and an
``AttributeError``).
"""

from __future__ import annotations

import inspect
from typing import Protocol, runtime_checkable

import numpy as np

from mvvbench.skeleton.joints import NUM_JOINTS

UNIT_NORM_TOLERANCE = 1e-3


@runtime_checkable
class PoseEmbedding(Protocol):
    """Descriptor -> pose map."""

    def fit(self, descriptors: np.ndarray, poses: np.ndarray) -> PoseEmbedding:
        """Learn from ``descriptors`` (N, D) float32 and ``poses`` (N, 21, 4) unit wxyz; returns self."""
        ...

    def predict(self, descriptors: np.ndarray) -> np.ndarray:
        """(M, 21, 4) float64 unit quaternions, wxyz, for ``descriptors`` (M, D)."""
        ...


class ProbabilisticPoseEmbedding(PoseEmbedding, Protocol):
    """An embedding that also says how sure it is (the GP variants); tell one by :func:`predicts_std`."""

    def predict(self, descriptors: np.ndarray, *, return_std: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """(M, 21, 4) unit wxyz quaternions; with ``return_std`` also the (M,) predictive standard
        deviation (root of the mean latent variance over the 84 quaternion components)."""
        ...


def predicts_std(embedding: object) -> bool:
    """Whether ``embedding.predict`` takes ``return_std`` (scikit-learn's way to ask for uncertainty)."""
    return "return_std" in inspect.signature(embedding.predict).parameters


def check_training_pairs(descriptors: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validated training pairs: descriptors (N, D) float32, poses (N, 21, 4) float64 unit wxyz.

    Raises:
        ValueError naming the offending shape, row or joint.
    """
    descriptors = np.asarray(descriptors, dtype=np.float32)
    poses = np.asarray(poses, dtype=np.float64)
    if descriptors.ndim != 2 or descriptors.shape[0] == 0 or descriptors.shape[1] == 0:
        raise ValueError(f"expected descriptors of shape (N, D) with N, D > 0, got {descriptors.shape}")
    if poses.shape != (descriptors.shape[0], NUM_JOINTS, 4):
        raise ValueError(f"expected poses of shape ({descriptors.shape[0]}, {NUM_JOINTS}, 4) wxyz, got {poses.shape}")
    _check_finite(descriptors, "descriptors")
    _check_finite(poses, "poses")
    norms = np.linalg.norm(poses, axis=-1)
    off = np.abs(norms - 1.0) > UNIT_NORM_TOLERANCE
    if off.any():
        frame, joint = (int(i) for i in np.argwhere(off)[0])
        norm = norms[frame, joint]
        raise ValueError(f"poses must be unit quaternions: frame {frame}, joint {joint} has norm {norm:.4g}")
    return descriptors, poses / norms[..., None]


def check_query(descriptors: np.ndarray, dimension: int) -> np.ndarray:
    """Validated query descriptors (M, ``dimension``) float32."""
    descriptors = np.asarray(descriptors, dtype=np.float32)
    if descriptors.ndim != 2 or descriptors.shape[1] != dimension:
        raise ValueError(f"expected query descriptors of shape (M, {dimension}), got {descriptors.shape}")
    _check_finite(descriptors, "query descriptors")
    return descriptors


def _check_finite(values: np.ndarray, name: str) -> None:
    if not np.isfinite(values).all():
        row = int(np.argwhere(~np.isfinite(values))[0][0])
        raise ValueError(f"{name} hold NaN or inf (first in row {row})")
