# GP-LVM (eq. 14): a latent space over the joint space C x Q, latent inference at test time.
method: gplvm
description: Bayesian GP-LVM over the joint space C x Q (eq. 14)
gplvm:
  _target_: mvvbench.embeddings.gplvm.GPLVMEmbedding  # the estimator; the keys below are its arguments
  pca_dims: 16              # descriptor components in the joint vector; null = raw descriptors
  latent_dims: 8
  inducing_points: 64
  iterations: 1000          # Adam steps on the ELBO
  batch_size: 256
  learning_rate: 0.03
  inference_steps: 100      # Adam steps on a new descriptor's latent point
  inference_learning_rate: 0.05
  inference_batch: 256
  device: auto
  dtype: float32
  seed: 0
