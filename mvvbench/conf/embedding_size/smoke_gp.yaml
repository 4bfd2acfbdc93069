# Profile smoke's sizes of conf/embedding/gp.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Seconds, for tests.
gp: {pca_dims: 8, inducing_points: 32, iterations: 20}
