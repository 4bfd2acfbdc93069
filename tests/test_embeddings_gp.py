"""GP regression embedding: eq. 15 exactly, its marginal likelihood, variance, sparse scale."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from support.synthetic import smooth_pose_mapping

from mvvbench.embeddings import NearestNeighbourEmbedding, predicts_std
from mvvbench.embeddings.gp_regression import GaussianProcessEmbedding, SharedKernelGP, _SharedOutputGaussianNLL
from mvvbench.evaluation import joint_angle_error_deg


def _regression_data(n: int, d: int = 3, t: int = 5, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, d))
    Y = np.sin(X @ rng.normal(size=(d, t))) + 0.05 * rng.normal(size=(n, t))
    return torch.as_tensor(X), torch.as_tensor(Y)


def test_shared_output_likelihood_gradient_matches_autograd():
    X, Y = _regression_data(12)
    distances = torch.cdist(X, X)

    def covariance(log_lengthscale: torch.Tensor, log_noise: torch.Tensor) -> torch.Tensor:
        rbf = torch.exp(-0.5 * distances**2 / torch.exp(2 * log_lengthscale))
        return rbf + torch.exp(log_noise) * torch.eye(12, dtype=torch.float64)

    theta = (torch.tensor(0.1, dtype=torch.float64, requires_grad=True), torch.tensor(-2.0, dtype=torch.float64, requires_grad=True))
    torch.autograd.gradcheck(lambda a, b: _SharedOutputGaussianNLL.apply(covariance(a, b), Y), theta)
    chol = torch.linalg.cholesky(covariance(*theta))
    direct = 0.5 * (Y * torch.cholesky_solve(Y, chol)).sum() + Y.shape[1] * torch.log(torch.diagonal(chol)).sum()
    assert _SharedOutputGaussianNLL.apply(covariance(*theta), Y).item() == pytest.approx(direct.item())


def _set_hyperparameters(gp: SharedKernelGP, *, lengthscale: float, amplitude: float, noise: float) -> None:
    gp.kernel.base_kernel.lengthscale = lengthscale
    gp.kernel.outputscale = amplitude
    gp.likelihood.noise = noise


def test_exact_posterior_is_eq_15_and_equals_scikit_learn_at_the_same_hyperparameters():
    X, Y = _regression_data(80)
    Xs, _ = _regression_data(20, seed=1)
    gp = SharedKernelGP(X, Y, variant="exact", inducing_points=1, ard=False, seed=0)
    _set_hyperparameters(gp, lengthscale=0.8, amplitude=1.5, noise=0.01)
    gp.cache_posterior()
    mean, variance = gp.posterior(Xs)
    kernel = ConstantKernel(1.5) * RBF(0.8) + WhiteKernel(0.01)
    reference = GaussianProcessRegressor(kernel, optimizer=None, alpha=1e-6 * 1.5).fit(X.numpy(), Y.numpy())
    ref_mean, ref_std = reference.predict(Xs.numpy(), return_std=True)
    np.testing.assert_allclose(mean.numpy(), ref_mean, atol=1e-6)
    np.testing.assert_allclose(variance.numpy() + 0.01, ref_std[:, 0] ** 2, atol=1e-6)  # sklearn adds the noise
    nll = gp.negative_log_marginal_likelihood().item() * Y.numel()
    assert nll == pytest.approx(-reference.log_marginal_likelihood_value_, rel=1e-6)


def test_sparse_bound_with_every_point_inducing_equals_the_exact_likelihood():
    X, Y = _regression_data(60)
    exact = SharedKernelGP(X, Y, variant="exact", inducing_points=60, ard=False, seed=0)
    sparse = SharedKernelGP(X, Y, variant="sparse", inducing_points=60, ard=False, seed=0)
    for gp in (exact, sparse):
        _set_hyperparameters(gp, lengthscale=1.2, amplitude=0.7, noise=0.05)
    assert sparse.negative_log_marginal_likelihood().item() == pytest.approx(exact.negative_log_marginal_likelihood().item(), rel=1e-5)
    few = SharedKernelGP(X, Y, variant="sparse", inducing_points=5, ard=False, seed=0)
    _set_hyperparameters(few, lengthscale=1.2, amplitude=0.7, noise=0.05)
    assert few.negative_log_marginal_likelihood().item() > exact.negative_log_marginal_likelihood().item()


@pytest.mark.parametrize("variant", ["exact", "sparse"])
def test_gp_recovers_a_smooth_mapping_better_than_nearest_neighbour(variant):
    descriptors, poses = smooth_pose_mapping(400, descriptor_dims=32, seed=0)
    queries, truth = smooth_pose_mapping(100, descriptor_dims=32, seed=1)
    gp = GaussianProcessEmbedding(variant=variant, pca_dims=16, inducing_points=64, iterations=25)
    estimate = gp.fit(descriptors, poses).predict(queries)
    nn_estimate = NearestNeighbourEmbedding().fit(descriptors, poses).predict(queries)
    np.testing.assert_allclose(np.linalg.norm(estimate, axis=-1), 1.0)
    gp_error = joint_angle_error_deg(truth, estimate).mean()
    assert gp_error < 0.5 * joint_angle_error_deg(truth, nn_estimate).mean()
    assert predicts_std(gp) and not predicts_std(NearestNeighbourEmbedding())


def test_predictive_variance_grows_away_from_the_training_data():
    descriptors, poses = smooth_pose_mapping(200, descriptor_dims=8, seed=2)
    gp = GaussianProcessEmbedding(variant="exact", pca_dims=None, iterations=15).fit(descriptors, poses)
    direction = np.random.default_rng(3).normal(size=8).astype(np.float32)
    direction /= np.linalg.norm(direction)
    path = descriptors[:1] + np.linspace(0.0, 20.0, 6)[:, None] * direction
    _, std = gp.predict(path.astype(np.float32), return_std=True)
    variance = std**2
    assert (np.diff(variance) > -1e-9).all() and variance[-1] > 20 * variance[0]
    _, seen = gp.predict(descriptors[:50], return_std=True)
    unseen = descriptors[:50] + 10.0
    assert gp.predict(unseen, return_std=True)[1].min() > seen.max()


def test_sparse_gp_fits_ten_thousand_pairs():
    descriptors, poses = smooth_pose_mapping(10_000, descriptor_dims=16, seed=4)
    gp = GaussianProcessEmbedding(variant="sparse", pca_dims=None, inducing_points=32, iterations=4)
    estimate, std = gp.fit(descriptors, poses).predict(descriptors[:500], return_std=True)
    assert estimate.shape == (500, 21, 4) and std.shape == (500,)
    assert np.isfinite(estimate).all() and (std >= 0).all()
    assert gp.hyperparameters_["noise"] > 0


def test_fitted_gp_survives_pickling():
    descriptors, poses = smooth_pose_mapping(100, descriptor_dims=8, seed=5)
    gp = GaussianProcessEmbedding(variant="sparse", pca_dims=4, inducing_points=16, iterations=5)
    gp.fit(descriptors, poses)
    restored = pickle.loads(pickle.dumps(gp))
    np.testing.assert_array_equal(restored.predict(descriptors[:10]), gp.predict(descriptors[:10]))


def test_hyperparameters_from_a_subset_then_a_posterior_over_every_pair():
    descriptors, poses = smooth_pose_mapping(400, descriptor_dims=8, seed=6)
    queries, truth = smooth_pose_mapping(100, descriptor_dims=8, seed=7)
    options = {"variant": "exact", "pca_dims": None, "iterations": 10}
    all_pairs = GaussianProcessEmbedding(**options, hyperparameter_subset=80).fit(descriptors, poses)
    subset_only = GaussianProcessEmbedding(**options).fit(descriptors[:80], poses[:80])
    error_all = joint_angle_error_deg(truth, all_pairs.predict(queries)).mean()
    assert error_all < 0.8 * joint_angle_error_deg(truth, subset_only.predict(queries)).mean()
