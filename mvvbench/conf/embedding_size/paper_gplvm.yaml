# Profile paper's sizes of conf/embedding/gplvm.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Ballet's ~7.5k training frames, GPU or patient CPU.
gplvm: {pca_dims: 32, latent_dims: 8, inducing_points: 128, iterations: 1000, inference_steps: 100}
