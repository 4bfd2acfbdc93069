"""GP-LVM embedding (sec. 3.3.3, eq. 14): a latent space shared by descriptors and poses.

Each training pair becomes one joint vector ``y_i = [c_i, q_i]``: the (PCA-reduced,
standardised) descriptor next to the 84 sign-aligned, standardised quaternion components.
gpytorch's Bayesian GP-LVM (``BayesianGPLVM`` with a ``VariationalLatentVariable`` under a
N(0, I) prior, sparse variational GPs over inducing points) learns latent points x_i and a
GP decoder from the latent space to every component of y; the descriptor components form
the descriptor decoder and the quaternion components the pose decoder. One ARD RBF kernel
is shared, each output has its own inducing values and noise.

At test time a new descriptor c* is explained, not regressed: starting from the latent mean
of its nearest training descriptor, x* follows Adam steps on
``-log p(c* | x*) - log p(x*)`` under the descriptor decoder's predictive marginals; the pose
decoder's mean at x* is the estimate, its latent variance the confidence
(``predict(..., return_std=True)`` returns its root).
"""

from __future__ import annotations

import gpytorch
import numpy as np
import torch
from gpytorch.models.gplvm import BayesianGPLVM, VariationalLatentVariable
from gpytorch.variational import CholeskyVariationalDistribution, VariationalStrategy
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted
from tqdm.auto import tqdm

from mvvbench.embeddings.base import check_query, check_training_pairs
from mvvbench.embeddings.gp_regression import resolve_device
from mvvbench.embeddings.nearest import DescriptorIndex
from mvvbench.embeddings.preprocessing import DescriptorReducer, PoseStandardiser

_INITIAL_LATENT_LOG_SIGMA = float(np.log(np.expm1(0.1)))  # softplus^-1 of a 0.1 standard deviation


class JointSpaceGPLVM(BayesianGPLVM):
    """Bayesian GP-LVM: latent (N, L) -> joint vectors (N, data_dim), one GP per output column."""

    def __init__(self, latent_init: torch.Tensor, data_dim: int, inducing_points: int, seed: int) -> None:
        n, latent_dims = latent_init.shape
        batch_shape = torch.Size([data_dim])
        generator = torch.Generator().manual_seed(seed)
        chosen = torch.randperm(n, generator=generator)[: min(inducing_points, n)]
        inducing = latent_init[chosen].expand(data_dim, -1, -1).clone()
        q_u = CholeskyVariationalDistribution(inducing.shape[1], batch_shape=batch_shape)
        q_f = VariationalStrategy(self, inducing, q_u, learn_inducing_locations=True)
        prior = gpytorch.priors.NormalPrior(torch.zeros_like(latent_init), torch.ones_like(latent_init))
        latent = VariationalLatentVariable(n, data_dim, latent_dims, latent_init.clone(), prior)
        # gpytorch starts q(x) at a random spread of order 1, as wide as the prior; a narrow
        # start keeps the PCA initialisation informative while the decoders take shape.
        with torch.no_grad():
            latent.q_log_sigma.fill_(_INITIAL_LATENT_LOG_SIGMA)
        super().__init__(latent, q_f)
        self.mean_module = gpytorch.means.ZeroMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=latent_dims))

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def _pca_scores(values: np.ndarray, dims: int) -> np.ndarray:
    """(N, dims) principal-component scores of centred ``values`` (N, D), scaled to unit overall variance."""
    centred = values - values.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    scores = centred @ vt[:dims].T
    if scores.shape[1] < dims:  # fewer components than latent dimensions: pad with small noise
        pad = np.random.default_rng(0).normal(scale=1e-2, size=(scores.shape[0], dims - scores.shape[1]))
        scores = np.concatenate([scores, pad], axis=1)
    return scores / max(float(scores.std()), 1e-12)


class GPLVMEmbedding(BaseEstimator):
    """P_nle by a GP-LVM over C x Q, with latent inference for new descriptors.

    ``device`` is ``auto`` (CUDA when available), ``cpu`` or any torch device string; ``dtype``
    a torch dtype name. Fitted attributes: ``model_`` (:class:`JointSpaceGPLVM`) and
    ``likelihood_`` (its Gaussian likelihood, one noise per output), ``latent_means_`` (N, L)
    training latents, ``reducer_`` and ``descriptor_scale_`` (Dc,) (descriptor -> standardised
    ``c``), ``descriptor_index_`` (:class:`DescriptorIndex` over the standardised training ``c``),
    ``descriptor_dims_`` (Dc), ``pose_standardiser_``, ``device_``, ``dtype_``, ``n_features_in_`` (D).
    """

    def __init__(
        self,
        *,
        pca_dims: int | None = 16,
        latent_dims: int = 8,
        inducing_points: int = 64,
        iterations: int = 1000,
        batch_size: int = 256,
        learning_rate: float = 0.03,
        inference_steps: int = 100,
        inference_learning_rate: float = 0.05,
        inference_batch: int = 256,
        device: str = "auto",
        dtype: str = "float32",
        seed: int = 0,
    ) -> None:
        self.pca_dims = pca_dims
        self.latent_dims = latent_dims
        self.inducing_points = inducing_points
        self.iterations = iterations
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.inference_steps = inference_steps
        self.inference_learning_rate = inference_learning_rate
        self.inference_batch = inference_batch
        self.device = device
        self.dtype = dtype
        self.seed = seed

    def _tensor(self, values: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(values, dtype=self.dtype_, device=self.device_)

    def fit(self, descriptors: np.ndarray, poses: np.ndarray) -> GPLVMEmbedding:
        """Learn latents and decoders from ``descriptors`` (N, D) and ``poses`` (N, 21, 4) unit wxyz."""
        for name, value in (
            ("latent_dims", self.latent_dims),
            ("inducing_points", self.inducing_points),
            ("iterations", self.iterations),
            ("batch_size", self.batch_size),
            ("inference_batch", self.inference_batch),
        ):
            if value < 1:
                raise ValueError(f"{name} must be positive, got {value}")
        if self.inference_steps < 0:
            raise ValueError(f"inference_steps must be >= 0, got {self.inference_steps}")
        descriptors, poses = check_training_pairs(descriptors, poses)
        self.device_ = resolve_device(self.device)
        self.dtype_ = getattr(torch, self.dtype)
        torch.manual_seed(self.seed)  # q(u)'s start and the ELBO's latent samples draw from torch's generator
        self.n_features_in_ = descriptors.shape[1]
        self.reducer_ = DescriptorReducer(self.pca_dims, seed=self.seed)
        reduced = self.reducer_.fit_transform(descriptors)
        self.descriptor_scale_ = np.where(reduced.std(axis=0) > 1e-8, reduced.std(axis=0), 1.0)
        c = reduced / self.descriptor_scale_
        self.pose_standardiser_ = PoseStandardiser()
        q = self.pose_standardiser_.fit_transform(poses)
        self.descriptor_dims_ = c.shape[1]
        joint = np.concatenate([c, q], axis=1)
        Y = self._tensor(joint)
        latent_init = self._tensor(_pca_scores(joint, self.latent_dims))
        model = JointSpaceGPLVM(latent_init, joint.shape[1], self.inducing_points, self.seed)
        model = model.to(self.device_, self.dtype_)
        likelihood = gpytorch.likelihoods.GaussianLikelihood(batch_shape=torch.Size([joint.shape[1]]))
        likelihood = likelihood.to(self.device_, self.dtype_)
        elbo = gpytorch.mlls.VariationalELBO(likelihood, model, num_data=len(Y))
        optimiser = torch.optim.Adam([*model.parameters(), *likelihood.parameters()], lr=self.learning_rate)
        generator = torch.Generator().manual_seed(self.seed)
        batch = min(self.batch_size, len(Y))
        model.train()
        likelihood.train()
        for _ in tqdm(range(self.iterations), desc="GP-LVM ELBO", leave=False, disable=None):
            rows = torch.randperm(len(Y), generator=generator)[:batch].to(self.device_)
            optimiser.zero_grad()
            latent_sample = model.sample_latent_variable()[rows]
            loss = -elbo(model(latent_sample), Y[rows].T).sum()
            loss.backward()
            optimiser.step()
        for parameter in [*model.parameters(), *likelihood.parameters()]:
            parameter.requires_grad_(False)
        model.eval()
        likelihood.eval()
        self.model_, self.likelihood_ = model, likelihood
        self.latent_means_ = model.X.q_mu.detach()
        # The eval-mode strategy caches chol(k(Z, Z)) from its first call, sliced out of a kernel
        # over [Z, x]; built without grad it carries no graph into the latent inference steps.
        with torch.no_grad():
            model(self.latent_means_[:1])
        self.descriptor_index_ = DescriptorIndex(c.astype(np.float32))
        return self

    def _marginals(self, latent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoder predictive mean and latent variance, each (data_dim, M), at latent points (M, L)."""
        output = self.model_(latent)
        return output.mean, output.variance

    def _infer_latent(self, c: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
        """Latent points (M, L) that best explain standardised descriptors ``c`` (M, Dc), from ``start``."""
        latent = start.clone().requires_grad_(True)
        optimiser = torch.optim.Adam([latent], lr=self.inference_learning_rate)
        noise = self.likelihood_.noise.reshape(-1, 1)[: self.descriptor_dims_]
        for _ in range(self.inference_steps):
            optimiser.zero_grad()
            mean, variance = self._marginals(latent)
            total = variance[: self.descriptor_dims_] + noise
            data_term = 0.5 * ((c.T - mean[: self.descriptor_dims_]) ** 2 / total + torch.log(total)).sum()
            loss = data_term + 0.5 * (latent**2).sum()
            loss.backward()
            optimiser.step()
        return latent.detach()

    def predict(self, descriptors: np.ndarray, *, return_std: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """(M, 21, 4) unit wxyz pose-decoder means for ``descriptors`` (M, D).

        With ``return_std`` also the (M,) latent predictive standard deviation, quaternion units:
        the root of the mean over the 84 components of their variance.
        """
        check_is_fitted(self)
        queries = check_query(descriptors, self.n_features_in_)
        c = (self.reducer_.transform(queries) / self.descriptor_scale_).astype(np.float32)
        _, nearest = self.descriptor_index_.query(c, k=1)
        means, variances = [], []
        for begin in tqdm(range(0, len(c), self.inference_batch), desc="GP-LVM latent inference", leave=False, disable=None):
            rows = slice(begin, begin + self.inference_batch)
            latent = self._infer_latent(self._tensor(c[rows]), self.latent_means_[nearest[rows, 0]])
            with torch.no_grad():
                mean, variance = self._marginals(latent)
            means.append(mean[self.descriptor_dims_ :].T.cpu().numpy().astype(np.float64))
            variances.append(variance[self.descriptor_dims_ :].mean(dim=0).cpu().numpy().astype(np.float64))
        mean = np.concatenate(means) if means else np.zeros((0, 84))
        poses = self.pose_standardiser_.inverse(mean)
        if not return_std:
            return poses
        variance = np.concatenate(variances) if variances else np.zeros(0)
        # Mean of per-component variances in quaternion units (the pose standardiser's scales).
        return poses, np.sqrt(self.pose_standardiser_.component_variance(variance))
