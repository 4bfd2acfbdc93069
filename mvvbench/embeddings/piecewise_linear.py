"""Piecewise linear embedding P_ple (sec. 3.3.2, eq. 11): geodesic-weighted neighbours on a graph.

The training descriptors are the nodes of an undirected k-nearest-neighbour graph whose edges,
straight segments weighted by their Euclidean length, form a piecewise linear manifold over
descriptor space. Geodesic approximation (ours; the paper only says "proportional to geodesic
distance on the graph manifold"):

1. project the query c onto the manifold: its foot point p on the nearest graph edge (u, v),
   at fraction t along it, searched among the edges of c's ``projection_candidates`` nearest
   nodes; h = |c - p| is the query's distance off the manifold;
2. the geodesic distance from c to a training node j is ``h + min(t |uv| + g(u, j),
   (1 - t) |uv| + g(v, j))`` with g the shortest-path length on the graph (Dijkstra,
   scipy.sparse.csgraph);
3. the K nodes of smallest geodesic distance are the neighbours J; their weights are inversely
   proportional to that distance, normalised to sum 1.

Attaching the query straight to its Euclidean neighbours would not do: by the triangle
inequality its geodesic distance to them would equal the Euclidean one. Projecting onto the
segments makes a query between two connected samples interpolate them, and keeps a sample
that is near in descriptor space but far along the manifold (another branch) from voting.
The pose is the sign-aligned weighted quaternion average of the neighbours, renormalised.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from mvvbench.embeddings.base import check_query, check_training_pairs
from mvvbench.embeddings.nearest import DescriptorIndex, SearchAlgorithm
from mvvbench.embeddings.pose_vectors import weighted_quaternion_average

_LIMIT_GROWTH = 4.0
_LIMIT_TRIES = 4


class PiecewiseLinearEmbedding(BaseEstimator):
    """P_ple: K geodesic neighbours on a kNN graph over the training descriptors.

    Fitted attributes: ``index_`` (:class:`DescriptorIndex`), ``descriptors_`` (N, D) float64 and
    ``poses_`` (N, 21, 4) unit wxyz training pairs, ``graph_`` (N, N) sparse edge lengths,
    ``distance_floor_`` (the smallest geodesic distance a weight divides by), ``n_features_in_`` (D).
    """

    def __init__(
        self,
        *,
        neighbours: int = 5,
        graph_neighbours: int = 5,
        projection_candidates: int = 3,
        algorithm: SearchAlgorithm = "brute",
    ) -> None:
        self.neighbours = neighbours
        self.graph_neighbours = graph_neighbours
        self.projection_candidates = projection_candidates
        self.algorithm = algorithm

    def fit(self, descriptors: np.ndarray, poses: np.ndarray) -> PiecewiseLinearEmbedding:
        """Build the graph over ``descriptors`` (N >= 2, D) float32; ``poses`` (N, 21, 4) unit wxyz."""
        for name, value in (
            ("neighbours", self.neighbours),
            ("graph_neighbours", self.graph_neighbours),
            ("projection_candidates", self.projection_candidates),
        ):
            if value < 1:
                raise ValueError(f"{name} must be at least 1, got {value}")
        descriptors, poses = check_training_pairs(descriptors, poses)
        n = descriptors.shape[0]
        if n < 2:
            raise ValueError(f"the piecewise linear embedding needs at least 2 training pairs, got {n}")
        self.index_ = DescriptorIndex(descriptors, self.algorithm)
        self.descriptors_ = descriptors.astype(np.float64)
        self.poses_ = poses
        self.n_features_in_ = descriptors.shape[1]
        self.graph_ = self._knn_graph(min(self.graph_neighbours, n - 1))
        lengths = self.graph_.data
        # Floor for a geodesic distance of 0 (a query on a training sample): weight ~ 1 on it.
        self.distance_floor_ = 1e-9 * max(float(np.median(lengths)), 1e-12)
        return self

    def _knn_graph(self, k: int) -> csr_matrix:
        n = len(self.index_)
        distances, indices = self.index_.query(self.index_.descriptors, k=k + 1)
        not_self = indices != np.arange(n)[:, None]
        # Keep the first k neighbours other than the node itself (duplicates may come first).
        keep = not_self & (np.cumsum(not_self, axis=1) <= k)
        rows = np.repeat(np.arange(n), keep.sum(axis=1))
        # Duplicated descriptors are at distance 0, which csgraph would read as "no edge".
        lengths = np.maximum(distances[keep], 1e-12)
        graph = csr_matrix((lengths, (rows, indices[keep])), shape=(n, n))
        return graph.maximum(graph.T).tocsr()

    def neighbour_weights(self, descriptors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The geodesic neighbours of each query and their weights.

        Args:
            descriptors: (M, D) queries.

        Returns:
            indices (M, K) int64 into the training set, weights (M, K) float64 summing to 1,
            geodesic distances (M, K) float64, nearest first; K = ``neighbours``. A query whose
            graph component holds fewer than K nodes gets zero-weight padding (distance inf).
        """
        check_is_fitted(self)
        queries = check_query(descriptors, self.n_features_in_).astype(np.float64)
        k = self.neighbours
        indices = np.zeros((len(queries), k), dtype=np.int64)
        weights = np.zeros((len(queries), k))
        geodesic = np.full((len(queries), k), np.inf)
        candidates = min(self.projection_candidates, len(self.index_))
        _, nearest_nodes = self.index_.query(queries.astype(np.float32), k=candidates)
        for row, (query, nodes) in enumerate(zip(queries, nearest_nodes)):
            found_indices, found_distances = self._geodesic_neighbours(query, nodes, k)
            inverse = 1.0 / np.maximum(found_distances, self.distance_floor_)
            count = len(found_indices)
            indices[row, :count] = found_indices
            indices[row, count:] = found_indices[0]
            weights[row, :count] = inverse / inverse.sum()
            geodesic[row, :count] = found_distances
        return indices, weights, geodesic

    def _geodesic_neighbours(self, query: np.ndarray, nodes: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Up to k (index, geodesic distance) pairs, nearest first, for one query (D,)."""
        starts = np.concatenate([np.full(self.graph_.indptr[u + 1] - self.graph_.indptr[u], u) for u in nodes])
        ends = np.concatenate([self.graph_.indices[self.graph_.indptr[u] : self.graph_.indptr[u + 1]] for u in nodes])
        origin = self.descriptors_[starts]
        direction = self.descriptors_[ends] - origin
        edge_length_sq = np.einsum("ed,ed->e", direction, direction)
        t = np.clip(np.einsum("ed,ed->e", query - origin, direction) / edge_length_sq, 0.0, 1.0)
        off_manifold = np.linalg.norm(query - (origin + t[:, None] * direction), axis=1)
        best = int(np.argmin(off_manifold))
        u, v, t_best, h = int(starts[best]), int(ends[best]), float(t[best]), float(off_manifold[best])
        edge_length = float(np.sqrt(edge_length_sq[best]))
        limit = 2.0 * float(np.linalg.norm(self.descriptors_[nodes[-1]] - query)) + edge_length
        for attempt in range(_LIMIT_TRIES + 1):
            if attempt == _LIMIT_TRIES:
                limit = np.inf
            path = dijkstra(self.graph_, indices=[u, v], limit=limit)
            distance = h + np.minimum(t_best * edge_length + path[0], (1.0 - t_best) * edge_length + path[1])
            # A node beyond the search limit is at least this far, so nodes up to here are final.
            certain = h + min(t_best, 1.0 - t_best) * edge_length + limit
            reached = np.flatnonzero(np.isfinite(distance) & (distance <= certain))
            if len(reached) >= k or attempt == _LIMIT_TRIES:
                break
            limit *= _LIMIT_GROWTH
        order = reached[np.argsort(distance[reached], kind="stable")[:k]]
        return order, distance[order]

    def predict(self, descriptors: np.ndarray) -> np.ndarray:
        """(M, 21, 4) unit wxyz: the geodesic-weighted, sign-aligned average of K training poses."""
        indices, weights, _ = self.neighbour_weights(descriptors)
        return weighted_quaternion_average(self.poses_[indices], weights)
