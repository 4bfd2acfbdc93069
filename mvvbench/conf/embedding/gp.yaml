# GP regression (eq. 15 as docs/method.md reads it): reduced descriptors -> 84 quaternion components.
method: gp
description: GP regression descriptors -> quaternions (eq. 15), exact or sparse
gp:
  _target_: mvvbench.embeddings.gp_regression.GaussianProcessEmbedding  # the estimator; the keys below are its arguments
  variant: sparse           # sparse (SGPR, inducing points) | exact (Cholesky, N <= a few thousand)
  pca_dims: 32              # PCA of the descriptors before the GP; null = raw (centred) descriptors
  inducing_points: 256      # sparse only
  iterations: 100           # L-BFGS iterations on the marginal likelihood
  ard: false                # one length scale (eq. 12's gamma) or one per input dimension
  hyperparameter_subset: null  # fit hyperparameters on this many random pairs, then condition on all; null = all
  predict_batch: 2048
  device: auto              # auto = CUDA when available
  dtype: float64
  seed: 0
