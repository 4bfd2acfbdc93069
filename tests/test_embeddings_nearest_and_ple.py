"""NN and PLE embeddings: exact search, geodesic neighbours, weights, sign-aligned averaging."""

from __future__ import annotations

import numpy as np
import pytest
from support.synthetic import smooth_pose_mapping

from mvvbench.embeddings import (
    DescriptorIndex,
    NearestNeighbourEmbedding,
    NotFittedError,
    PiecewiseLinearEmbedding,
    PoseEmbedding,
)
from mvvbench.embeddings.pose_vectors import mean_rotation_per_joint
from mvvbench.evaluation import joint_angle_error_deg


def _poses_for(count: int, seed: int = 0) -> np.ndarray:
    return smooth_pose_mapping(count, descriptor_dims=8, seed=seed)[1]


def test_brute_force_and_kd_tree_find_the_same_neighbours():
    rng = np.random.default_rng(0)
    train = rng.normal(size=(300, 40)).astype(np.float32)
    queries = rng.normal(size=(50, 40)).astype(np.float32)
    brute_d, brute_i = DescriptorIndex(train, "brute").query(queries, k=4)
    tree_d, tree_i = DescriptorIndex(train, "kdtree").query(queries, k=4)
    np.testing.assert_array_equal(brute_i, tree_i)
    np.testing.assert_allclose(brute_d, tree_d, rtol=1e-5)
    exact = np.linalg.norm(train[None].astype(np.float64) - queries[:, None], axis=-1)
    np.testing.assert_allclose(brute_d[:, 0], exact.min(axis=1), rtol=1e-6)


@pytest.mark.parametrize("algorithm", ["brute", "kdtree"])
def test_nn_returns_the_pose_of_the_nearest_training_descriptor(algorithm):
    descriptors, poses = smooth_pose_mapping(200, descriptor_dims=16, seed=1)
    nn = NearestNeighbourEmbedding(algorithm=algorithm).fit(descriptors, poses)
    assert isinstance(nn, PoseEmbedding)
    np.testing.assert_allclose(nn.predict(descriptors[:20]), poses[:20], atol=1e-12)
    nudged = descriptors[:20] + 1e-4
    np.testing.assert_allclose(nn.predict(nudged), poses[:20], atol=1e-12)


def test_embeddings_name_bad_training_input():
    descriptors, poses = smooth_pose_mapping(10, descriptor_dims=4)
    bad = poses.copy()
    bad[3, 7] *= 2.0
    with pytest.raises(ValueError, match="frame 3, joint 7 has norm 2"):
        NearestNeighbourEmbedding().fit(descriptors, bad)
    with pytest.raises(ValueError, match=r"\(10, 21, 4\)"):
        NearestNeighbourEmbedding().fit(descriptors, poses[:, :20])
    nn = NearestNeighbourEmbedding().fit(descriptors, poses)
    with pytest.raises(ValueError, match=r"\(M, 4\), got \(2, 5\)"):
        nn.predict(np.zeros((2, 5), dtype=np.float32))
    with pytest.raises(NotFittedError):
        PiecewiseLinearEmbedding().predict(descriptors)


def _hairpin(spacing: float = 0.1, gap: float = 0.2, length: float = 6.0) -> np.ndarray:
    """2-D samples on a hairpin: branch A along y = 0 out to x = length, branch B back along y = gap."""
    xs = np.arange(0.0, length + 1e-9, spacing)
    branch_a = np.stack([xs, np.zeros_like(xs)], axis=1)
    branch_b = np.stack([xs[::-1], np.full_like(xs, gap)], axis=1)
    bend = np.array([[length + gap / 2, gap / 2]])
    return np.concatenate([branch_a, bend, branch_b]).astype(np.float32)


def test_ple_neighbours_follow_the_manifold_not_the_shortcut_across_a_fold():
    descriptors = _hairpin()
    branch_a = np.arange(61)
    ple = PiecewiseLinearEmbedding(neighbours=5, graph_neighbours=2).fit(descriptors, _poses_for(len(descriptors)))
    query = np.array([[3.0, 0.02]], dtype=np.float32)
    euclidean = np.argsort(np.linalg.norm(descriptors - query, axis=1))[:5]
    assert not np.isin(euclidean, branch_a).all()  # the fold's other branch is Euclidean-near ...
    indices, weights, geodesic = ple.neighbour_weights(query)
    assert np.isin(indices, branch_a).all()  # ... but far along the manifold
    assert weights.sum() == pytest.approx(1.0)
    assert (np.diff(geodesic[0]) >= 0).all() and (np.diff(weights[0]) <= 1e-12).all()


def test_ple_weights_a_query_between_two_samples_equally_and_a_sample_itself_fully():
    descriptors = _hairpin()
    poses = _poses_for(len(descriptors))
    ple = PiecewiseLinearEmbedding(neighbours=5, graph_neighbours=2).fit(descriptors, poses)
    indices, weights, _ = ple.neighbour_weights(np.array([[2.05, -0.01]], dtype=np.float32))
    assert set(indices[0, :2]) == {20, 21}
    assert weights[0, 0] == pytest.approx(weights[0, 1], rel=1e-6)
    indices, weights, _ = ple.neighbour_weights(descriptors[[30]])
    assert indices[0, 0] == 30 and weights[0, 0] > 1 - 1e-6
    assert joint_angle_error_deg(poses[[30]], ple.predict(descriptors[[30]])).max() < 1e-3


def test_ple_weights_sum_to_one_and_averaging_ignores_quaternion_signs():
    descriptors, poses = smooth_pose_mapping(300, descriptor_dims=16, seed=2)
    queries, _ = smooth_pose_mapping(40, descriptor_dims=16, seed=3)
    ple = PiecewiseLinearEmbedding().fit(descriptors, poses)
    _, weights, _ = ple.neighbour_weights(queries)
    assert weights.shape == (40, 5) and (weights >= 0).all()
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    flips = np.where(np.random.default_rng(4).random(poses.shape[:2] + (1,)) < 0.5, -1.0, 1.0)
    flipped = PiecewiseLinearEmbedding().fit(descriptors, poses * flips).predict(queries)
    np.testing.assert_allclose(joint_angle_error_deg(ple.predict(queries), flipped), 0.0, atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(flipped, axis=-1), 1.0)


def test_nn_and_ple_recover_a_smooth_mapping_and_ple_interpolates_better():
    descriptors, poses = smooth_pose_mapping(1500, descriptor_dims=32, latent_dims=2, seed=5)
    queries, truth = smooth_pose_mapping(100, descriptor_dims=32, latent_dims=2, seed=6)
    mean_pose = np.broadcast_to(mean_rotation_per_joint(poses), truth.shape)
    baseline = joint_angle_error_deg(truth, mean_pose).mean()
    nn_error = joint_angle_error_deg(truth, NearestNeighbourEmbedding().fit(descriptors, poses).predict(queries)).mean()
    ple_error = joint_angle_error_deg(truth, PiecewiseLinearEmbedding().fit(descriptors, poses).predict(queries)).mean()
    assert nn_error < 0.2 * baseline
    assert ple_error < nn_error
