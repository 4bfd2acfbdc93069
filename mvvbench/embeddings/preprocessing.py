"""Shared input and output transforms of the GP embeddings.

Descriptors: optionally PCA-reduced (a GP over 1K-4K raw dimensions is costly; docs/method.md
allows reducing them if it is config and reported), always centred. Poses: sign-aligned per
joint to the training set's mean rotation, flattened to 84 components and standardised per
component; the inverse renormalises each joint's quaternion.
"""

from __future__ import annotations

import numpy as np
from sklearn.decomposition import PCA

from mvvbench.embeddings.pose_vectors import from_vectors, mean_rotation_per_joint, normalise_or_fallback, to_vectors
from mvvbench.skeleton import quaternion as quat


class DescriptorReducer:
    """(N, D) descriptors -> (N, d) float64 centred coordinates, d = ``pca_dims`` or D."""

    def __init__(self, pca_dims: int | None, *, seed: int = 0) -> None:
        if pca_dims is not None and pca_dims < 1:
            raise ValueError(f"pca_dims must be positive or None, got {pca_dims}")
        self.pca_dims = pca_dims
        self.seed = seed
        self._pca: PCA | None = None
        self._mean: np.ndarray | None = None

    def fit_transform(self, descriptors: np.ndarray) -> np.ndarray:
        """Fit on training descriptors (N, D) and return their (N, d) coordinates."""
        descriptors = np.asarray(descriptors, dtype=np.float64)
        n, dimension = descriptors.shape
        if self.pca_dims is not None and self.pca_dims < min(n, dimension):
            self._pca = PCA(n_components=self.pca_dims, random_state=self.seed)
            return self._pca.fit_transform(descriptors)
        self._mean = descriptors.mean(axis=0)
        return descriptors - self._mean

    def transform(self, descriptors: np.ndarray) -> np.ndarray:
        """(M, d) coordinates of new descriptors (M, D)."""
        descriptors = np.asarray(descriptors, dtype=np.float64)
        if self._pca is not None:
            return self._pca.transform(descriptors)
        return descriptors - self._mean


class PoseStandardiser:
    """Poses (N, 21, 4) wxyz <-> standardised sign-aligned (N, 84) targets."""

    def fit_transform(self, poses: np.ndarray) -> np.ndarray:
        """Fit the reference and component scales on training poses; return their (N, 84) targets."""
        self.reference = mean_rotation_per_joint(poses)
        vectors = to_vectors(quat.align_signs(poses, self.reference))
        self.mean = vectors.mean(axis=0)
        std = vectors.std(axis=0)
        self.scale = np.where(std > 1e-8, std, 1.0)
        return (vectors - self.mean) / self.scale

    def inverse(self, targets: np.ndarray) -> np.ndarray:
        """(M, 21, 4) unit wxyz from (M, 84) standardised targets."""
        return normalise_or_fallback(from_vectors(targets * self.scale + self.mean), self.reference)

    def component_variance(self, standardised_variance: np.ndarray) -> np.ndarray:
        """(M,) mean over the 84 components of a shared standardised variance (M,), in quaternion units^2."""
        return standardised_variance * float(np.mean(self.scale**2))
