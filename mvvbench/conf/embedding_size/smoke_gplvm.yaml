# Profile smoke's sizes of conf/embedding/gplvm.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Seconds, for tests.
gplvm: {pca_dims: 8, latent_dims: 4, inducing_points: 16, iterations: 40, inference_steps: 20}
