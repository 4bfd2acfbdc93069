"""GP-LVM embedding: a latent space over C x Q that explains new descriptors."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from support.synthetic import smooth_pose_mapping

from mvvbench.embeddings import NearestNeighbourEmbedding, predicts_std
from mvvbench.embeddings.gplvm import GPLVMEmbedding
from mvvbench.evaluation import joint_angle_error_deg


@pytest.fixture(scope="module")
def fitted() -> tuple[GPLVMEmbedding, np.ndarray, np.ndarray]:
    # Small enough to fit in seconds (the fit's cost grows with iterations x batch x inducing points,
    # each prediction's with queries x inference steps), with a wide margin on every check below.
    descriptors, poses = smooth_pose_mapping(200, descriptor_dims=16, latent_dims=2, seed=0)
    model = GPLVMEmbedding(pca_dims=6, latent_dims=2, inducing_points=16, iterations=100, batch_size=100, inference_steps=20, device="cpu")
    return model.fit(descriptors, poses), descriptors, poses


def test_gplvm_recovers_a_smooth_mapping_better_than_nearest_neighbour(fitted):
    model, descriptors, poses = fitted
    queries, truth = smooth_pose_mapping(40, descriptor_dims=16, latent_dims=2, seed=1)
    estimate = model.predict(queries)
    np.testing.assert_allclose(np.linalg.norm(estimate, axis=-1), 1.0, atol=1e-6)
    nn_error = joint_angle_error_deg(truth, NearestNeighbourEmbedding().fit(descriptors, poses).predict(queries)).mean()
    assert joint_angle_error_deg(truth, estimate).mean() < nn_error
    assert predicts_std(model)


def test_gplvm_latent_inference_improves_on_its_nearest_neighbour_start(fitted):
    model, _, _ = fitted
    queries, truth = smooth_pose_mapping(40, descriptor_dims=16, latent_dims=2, seed=2)
    inferred = joint_angle_error_deg(truth, model.predict(queries)).mean()
    steps = model.inference_steps
    model.inference_steps = 0  # decode the nearest training latent as it is
    try:
        start = joint_angle_error_deg(truth, model.predict(queries)).mean()
    finally:
        model.inference_steps = steps
    assert inferred < start


def test_gplvm_variance_is_larger_for_descriptors_unlike_any_training_one(fitted):
    model, descriptors, _ = fitted
    _, seen_std = model.predict(descriptors[:40], return_std=True)
    _, unseen_std = model.predict(descriptors[:40] + 3.0, return_std=True)
    assert np.median(unseen_std**2) > 2 * np.median(seen_std**2)
    assert (seen_std >= 0).all()


def test_fitted_gplvm_survives_pickling(fitted):
    model, descriptors, _ = fitted
    restored = pickle.loads(pickle.dumps(model))
    np.testing.assert_allclose(restored.predict(descriptors[:8]), model.predict(descriptors[:8]), atol=1e-6)
