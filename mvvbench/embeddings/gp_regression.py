"""GP regression embedding P_nle (sec. 3.3.3, eq. 15 as docs/method.md reads it).

``q* = k(c*, C) [k(C, C) + s^2 I]^-1 Q``: a Gaussian process from (PCA-reduced) descriptors to
the 84 sign-aligned, standardised quaternion components, renormalised per joint afterwards.

Multi-output choice: the 84 outputs share one kernel and one noise (eq. 15 has a single
``k`` and ``s``), so the exact model factors ``k(C, C) + s^2 I`` once and solves for all 84
columns; scikit-learn's GaussianProcessRegressor builds the same model for a 2-D target.
Kernel and noise are gpytorch modules (``ScaleKernel(RBFKernel)``: amplitude alpha and length
scale 1/sqrt(gamma) of eq. 12; ``GaussianLikelihood``: s^2), fitted by maximising the log
marginal likelihood with L-BFGS. gpytorch's ExactGP factors the kernel once per output column
and its predictive path does not take an (84, N) target with a shared kernel, so the
likelihood and posterior are written here in a few lines of torch.linalg over gpytorch's
kernel.

Variants:
- ``exact``: Cholesky of the N x N kernel matrix, O(N^3) time, O(N^2) memory.
- ``sparse``: Titsias' collapsed variational bound (SGPR) with M learnt inducing inputs,
  O(N M^2) time and O(N M) memory, so 10k+ training pairs fit in memory and minutes.
``hyperparameter_subset`` fits the hyperparameters on that many random pairs and then
conditions on all of them: for the exact variant one O(N^3) factorisation replaces dozens.

The predictive variance is that of the latent function (noise excluded): it is the same for
all outputs and grows towards the amplitude away from the training descriptors;
``predict(..., return_std=True)`` returns its root.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import gpytorch
import numpy as np
import torch
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted
from tqdm.auto import tqdm

from mvvbench.embeddings.base import check_query, check_training_pairs
from mvvbench.embeddings.preprocessing import DescriptorReducer, PoseStandardiser

GPVariant = Literal["exact", "sparse"]
_JITTER = 1e-6
_LENGTHSCALE_SAMPLE = 1000


def resolve_device(device: str) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; any other string is passed to torch."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def median_pairwise_distance(X: torch.Tensor, seed: int) -> float:
    """Median Euclidean distance between distinct rows of a random subset of ``X`` (N, d)."""
    generator = torch.Generator().manual_seed(seed)
    subset = X[torch.randperm(X.shape[0], generator=generator)[:_LENGTHSCALE_SAMPLE].to(X.device)]
    distances = torch.cdist(subset, subset)
    upper = distances[torch.triu(torch.ones_like(distances, dtype=torch.bool), diagonal=1)]
    return float(upper.median()) if upper.numel() else 1.0


class _SharedOutputGaussianNLL(torch.autograd.Function):
    """``0.5 tr(Y^T K^-1 Y) + T/2 log det K`` for K (N, N) SPD and Y (N, T), with an analytic gradient.

    The gradient ``0.5 (T K^-1 - alpha alpha^T)``, alpha = K^-1 Y, costs one Cholesky inverse;
    autograd through ``cholesky`` and ``cholesky_solve`` is several times slower.
    """

    @staticmethod
    def forward(ctx: Any, covariance: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        chol = torch.linalg.cholesky(covariance)
        alpha = torch.cholesky_solve(targets, chol)
        ctx.save_for_backward(chol, alpha)
        ctx.outputs = targets.shape[1]
        return 0.5 * (targets * alpha).sum() + ctx.outputs * torch.log(torch.diagonal(chol)).sum()

    @staticmethod
    def backward(ctx: Any, grad_output: torch.Tensor) -> tuple[torch.Tensor, None]:
        chol, alpha = ctx.saved_tensors
        grad = ctx.outputs * torch.cholesky_inverse(chol) - alpha @ alpha.T
        return 0.5 * grad_output * grad, None


class SharedKernelGP(torch.nn.Module):
    """GP regression X (N, d) -> Y (N, T) with one RBF kernel and one noise for all T outputs."""

    def __init__(self, X: torch.Tensor, Y: torch.Tensor, *, variant: GPVariant, inducing_points: int, ard: bool, seed: int) -> None:
        super().__init__()
        if variant not in ("exact", "sparse"):
            raise ValueError(f"unknown GP variant {variant!r}; expected 'exact' or 'sparse'")
        self.variant = variant
        self.register_buffer("X", X)
        self.register_buffer("Y", Y)
        self.kernel = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=X.shape[1] if ard else None))
        self.likelihood = gpytorch.likelihoods.GaussianLikelihood()
        self.kernel.base_kernel.lengthscale = median_pairwise_distance(X, seed)
        self.kernel.outputscale = 1.0
        self.likelihood.noise = 0.01
        if variant == "sparse":
            generator = torch.Generator().manual_seed(seed)
            chosen = torch.randperm(X.shape[0], generator=generator)[: min(inducing_points, X.shape[0])]
            self.inducing = torch.nn.Parameter(X[chosen.to(X.device)].clone())
        self.to(dtype=X.dtype, device=X.device)

    @property
    def noise(self) -> torch.Tensor:
        return self.likelihood.noise.squeeze()

    def _k(self, A: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
        return self.kernel(A, B).to_dense()

    def _eye(self, n: int) -> torch.Tensor:
        return torch.eye(n, dtype=self.X.dtype, device=self.X.device)

    def _training_covariance(self) -> torch.Tensor:
        """k(X, X) + (s^2 + jitter) I, (N, N)."""
        diagonal = self.noise + _JITTER * self.kernel.outputscale
        return self._k(self.X, self.X) + diagonal * self._eye(self.X.shape[0])

    def _sparse_factors(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """SGPR terms: L_u = chol(k(Z, Z)), A = L_u^-1 k(Z, X) / s, L_B = chol(I + A A^T), c = L_B^-1 A Y / s."""
        m = self.inducing.shape[0]
        noise_sd = self.noise.sqrt()
        inducing_covariance = self._k(self.inducing, self.inducing) + _JITTER * self.kernel.outputscale * self._eye(m)
        chol_u = torch.linalg.cholesky(inducing_covariance)
        A = torch.linalg.solve_triangular(chol_u, self._k(self.inducing, self.X), upper=False) / noise_sd
        chol_b = torch.linalg.cholesky(self._eye(m) + A @ A.T)
        c = torch.linalg.solve_triangular(chol_b, A @ self.Y, upper=False) / noise_sd
        return chol_u, A, chol_b, c

    def negative_log_marginal_likelihood(self) -> torch.Tensor:
        """Exact -log p(Y | X), or minus the SGPR lower bound, per output value (divided by N T)."""
        n, t = self.Y.shape
        if self.variant == "exact":
            value = _SharedOutputGaussianNLL.apply(self._training_covariance(), self.Y)
            return value / (n * t) + 0.5 * math.log(2 * math.pi)
        _, A, chol_b, c = self._sparse_factors()
        noise = self.noise
        kff_trace = self.kernel(self.X, diag=True).sum()
        bound = (
            -0.5 * n * t * math.log(2 * math.pi)
            - t * torch.log(torch.diagonal(chol_b)).sum()
            - 0.5 * n * t * torch.log(noise)
            - 0.5 * (self.Y**2).sum() / noise
            + 0.5 * (c**2).sum()
            - 0.5 * t * (kff_trace / noise - (A**2).sum())
        )
        return -bound / (n * t)

    def fit(self, iterations: int) -> None:
        """Maximise the (bound on the) marginal likelihood with L-BFGS, ``iterations`` at most."""
        optimiser = torch.optim.LBFGS(self.parameters(), lr=1.0, max_iter=iterations, line_search_fn="strong_wolfe")
        progress = tqdm(total=optimiser.defaults["max_eval"], desc=f"GP ({self.variant}) marginal likelihood", leave=False, disable=None)

        def closure() -> torch.Tensor:
            optimiser.zero_grad()
            loss = self.negative_log_marginal_likelihood()
            loss.backward()
            progress.update()
            progress.set_postfix(nll=f"{loss.item():.4f}")
            return loss

        self.train()
        optimiser.step(closure)
        progress.close()
        self.cache_posterior()

    @torch.no_grad()
    def cache_posterior(self) -> None:
        """Factor the fitted model once for ``posterior`` (called by ``fit``)."""
        if self.variant == "exact":
            self._chol = torch.linalg.cholesky(self._training_covariance())
            self._alpha = torch.cholesky_solve(self.Y, self._chol)
            return
        self._chol_u, _, self._chol_b, self._c = self._sparse_factors()

    @torch.no_grad()
    def posterior(self, Xs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior mean (M, T) and latent variance (M,) at test inputs ``Xs`` (M, d)."""
        prior_variance = self.kernel(Xs, diag=True)
        if self.variant == "exact":
            cross = self._k(self.X, Xs)
            mean = cross.T @ self._alpha
            v = torch.linalg.solve_triangular(self._chol, cross, upper=False)
            variance = prior_variance - (v**2).sum(dim=0)
        else:
            tmp_u = torch.linalg.solve_triangular(self._chol_u, self._k(self.inducing, Xs), upper=False)
            tmp_b = torch.linalg.solve_triangular(self._chol_b, tmp_u, upper=False)
            mean = tmp_b.T @ self._c
            variance = prior_variance - (tmp_u**2).sum(dim=0) + (tmp_b**2).sum(dim=0)
        return mean, variance.clamp_min(0.0)


class GaussianProcessEmbedding(BaseEstimator):
    """P_nle by GP regression: reduced descriptors -> 84 quaternion components, shared RBF kernel.

    ``device`` is ``auto`` (CUDA when available), ``cpu`` or any torch device string; ``dtype``
    a torch dtype name. Fitted attributes: ``gp_`` (:class:`SharedKernelGP`), ``reducer_``
    (:class:`DescriptorReducer`), ``pose_standardiser_`` (:class:`PoseStandardiser`),
    ``device_`` and ``dtype_`` (the torch device and dtype it runs on), ``n_features_in_`` (D).
    """

    def __init__(
        self,
        *,
        variant: GPVariant = "sparse",
        pca_dims: int | None = 32,
        inducing_points: int = 256,
        iterations: int = 100,
        ard: bool = False,
        hyperparameter_subset: int | None = None,
        predict_batch: int = 2048,
        device: str = "auto",
        dtype: str = "float64",
        seed: int = 0,
    ) -> None:
        self.variant = variant
        self.pca_dims = pca_dims
        self.inducing_points = inducing_points
        self.iterations = iterations
        self.ard = ard
        self.hyperparameter_subset = hyperparameter_subset
        self.predict_batch = predict_batch
        self.device = device
        self.dtype = dtype
        self.seed = seed

    def fit(self, descriptors: np.ndarray, poses: np.ndarray) -> GaussianProcessEmbedding:
        """Fit kernel, amplitude and noise on ``descriptors`` (N, D) and ``poses`` (N, 21, 4) unit wxyz."""
        if self.variant not in ("exact", "sparse"):
            raise ValueError(f"unknown GP variant {self.variant!r}; expected 'exact' or 'sparse'")
        if self.iterations < 1 or self.inducing_points < 1 or self.predict_batch < 1:
            raise ValueError("iterations, inducing_points and predict_batch must be positive")
        descriptors, poses = check_training_pairs(descriptors, poses)
        self.device_ = resolve_device(self.device)
        self.dtype_ = getattr(torch, self.dtype)
        self.n_features_in_ = descriptors.shape[1]
        self.reducer_ = DescriptorReducer(self.pca_dims, seed=self.seed)
        self.pose_standardiser_ = PoseStandardiser()
        X = self._tensor(self.reducer_.fit_transform(descriptors))
        Y = self._tensor(self.pose_standardiser_.fit_transform(poses))
        subset = slice(None)
        if self.hyperparameter_subset is not None and self.hyperparameter_subset < len(X):
            generator = torch.Generator().manual_seed(self.seed)
            subset = torch.randperm(len(X), generator=generator)[: self.hyperparameter_subset].to(self.device_)
        gp = SharedKernelGP(X[subset], Y[subset], variant=self.variant, inducing_points=self.inducing_points, ard=self.ard, seed=self.seed)
        gp.fit(self.iterations)
        # Hyperparameters from the subset, posterior over every pair (an O(N^3) factorisation once).
        gp.X, gp.Y = X, Y
        gp.cache_posterior()
        self.gp_ = gp
        return self

    def _tensor(self, values: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(values, dtype=self.dtype_, device=self.device_)

    @property
    def hyperparameters_(self) -> dict[str, float]:
        """Fitted amplitude alpha, length scale (mean over dimensions if ARD) and noise s^2, standardised units."""
        check_is_fitted(self)
        return {
            "amplitude": float(self.gp_.kernel.outputscale.detach()),
            "lengthscale": float(self.gp_.kernel.base_kernel.lengthscale.detach().mean()),
            "noise": float(self.gp_.noise.detach()),
        }

    def predict(self, descriptors: np.ndarray, *, return_std: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """(M, 21, 4) unit wxyz posterior-mean poses for ``descriptors`` (M, D).

        With ``return_std`` also the (M,) predictive standard deviation of the latent function
        (noise excluded), quaternion units: the root of the mean variance over the 84 components.
        """
        check_is_fitted(self)
        queries = self.reducer_.transform(check_query(descriptors, self.n_features_in_))
        means, variances = [], []
        for start in range(0, len(queries), self.predict_batch):
            mean, variance = self.gp_.posterior(self._tensor(queries[start : start + self.predict_batch]))
            means.append(mean.cpu().numpy())
            variances.append(variance.cpu().numpy())
        mean = np.concatenate(means) if means else np.zeros((0, self.gp_.Y.shape[1]))
        poses = self.pose_standardiser_.inverse(mean)
        if not return_std:
            return poses
        variance = np.concatenate(variances) if variances else np.zeros(0)
        return poses, np.sqrt(self.pose_standardiser_.component_variance(variance))
