"""Nearest-neighbour search over training descriptors, and the NN embedding (sec. 3.3.1, eq. 10).

Two searches give the same neighbours: a kd-tree (scipy's cKDTree, the paper's choice) and a
brute force over a matrix product. In 1K-4K dimensions a kd-tree cannot prune and the
brute force is faster; ``benchmarks/bench_nearest.py`` measures both, and brute force is the
default for that reason.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from mvvbench.embeddings.base import check_query, check_training_pairs

SearchAlgorithm = Literal["brute", "kdtree"]
_BRUTE_CHUNK_ELEMENTS = 1 << 24  # query x train distances held at once (64 MiB of float32)


class DescriptorIndex:
    """Exact k-nearest-neighbour search over (N, D) float32 training descriptors (Euclidean)."""

    def __init__(self, descriptors: np.ndarray, algorithm: SearchAlgorithm = "brute") -> None:
        if algorithm not in ("brute", "kdtree"):
            raise ValueError(f"unknown nearest-neighbour algorithm {algorithm!r}; expected 'brute' or 'kdtree'")
        self.descriptors = np.ascontiguousarray(descriptors, dtype=np.float32)
        if self.descriptors.ndim != 2 or self.descriptors.shape[0] == 0:
            raise ValueError(f"expected (N, D) descriptors with N > 0, got {self.descriptors.shape}")
        self.algorithm = algorithm
        if algorithm == "kdtree":
            self._tree = cKDTree(self.descriptors.astype(np.float64))
        else:
            self._squared_norms = np.einsum("nd,nd->n", self.descriptors, self.descriptors)

    def __len__(self) -> int:
        return self.descriptors.shape[0]

    def query(self, queries: np.ndarray, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest training descriptors of each query, nearest first.

        Args:
            queries: (M, D) descriptors.
            k: neighbours per query, 1 <= k <= N.

        Returns:
            distances (M, k) float64 Euclidean, indices (M, k) int64 into the training set.
        """
        queries = check_query(queries, self.descriptors.shape[1])
        if not 1 <= k <= len(self):
            raise ValueError(f"k must lie in [1, {len(self)}], got {k}")
        if self.algorithm == "kdtree":
            distances, indices = self._tree.query(queries.astype(np.float64), k=k)
            return distances.reshape(-1, k), indices.reshape(-1, k).astype(np.int64)
        return self._brute_query(queries, k)

    def _brute_query(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        rows = max(1, _BRUTE_CHUNK_ELEMENTS // len(self))
        indices = np.empty((queries.shape[0], k), dtype=np.int64)
        for start in range(0, queries.shape[0], rows):
            chunk = queries[start : start + rows]
            # |a - b|^2 = |a|^2 - 2 a.b + |b|^2; |a|^2 is the same along a row, so it can be left out.
            partial = self._squared_norms[None, :] - 2.0 * (chunk @ self.descriptors.T)
            indices[start : start + rows] = np.argpartition(partial, k - 1, axis=1)[:, :k]
        # Exact distances of the chosen few in float64, then order them (float32 cancellation aside).
        differences = self.descriptors[indices].astype(np.float64) - queries[:, None, :].astype(np.float64)
        distances = np.linalg.norm(differences, axis=-1)
        order = np.argsort(distances, axis=1, kind="stable")
        return np.take_along_axis(distances, order, 1), np.take_along_axis(indices, order, 1)


class NearestNeighbourEmbedding(BaseEstimator):
    """P_nn: the pose of the nearest training descriptor (eq. 10); no generalisation beyond training.

    Fitted attributes: ``index_`` (:class:`DescriptorIndex` over the training descriptors),
    ``poses_`` (N, 21, 4) unit wxyz training poses, ``n_features_in_`` (D).
    """

    def __init__(self, *, algorithm: SearchAlgorithm = "brute") -> None:
        self.algorithm = algorithm

    def fit(self, descriptors: np.ndarray, poses: np.ndarray) -> NearestNeighbourEmbedding:
        """Index ``descriptors`` (N, D) float32 with their ``poses`` (N, 21, 4) unit wxyz."""
        descriptors, poses = check_training_pairs(descriptors, poses)
        self.index_ = DescriptorIndex(descriptors, self.algorithm)
        self.poses_ = poses
        self.n_features_in_ = descriptors.shape[1]
        return self

    def predict(self, descriptors: np.ndarray) -> np.ndarray:
        """(M, 21, 4) unit wxyz: the training pose nearest to each of ``descriptors`` (M, D)."""
        check_is_fitted(self)
        _, indices = self.index_.query(descriptors, k=1)
        return self.poses_[indices[:, 0]].copy()
