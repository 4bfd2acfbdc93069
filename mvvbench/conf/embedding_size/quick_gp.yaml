# Profile quick's sizes of conf/embedding/gp.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Sized for a 2-core CPU (benchmarks/bench_gp.py).
gp: {pca_dims: 32, inducing_points: 128, iterations: 60}
