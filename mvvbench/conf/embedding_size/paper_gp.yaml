# Profile paper's sizes of conf/embedding/gp.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Ballet's ~7.5k training frames, GPU or patient CPU.
gp: {pca_dims: 64, inducing_points: 512, iterations: 200}
