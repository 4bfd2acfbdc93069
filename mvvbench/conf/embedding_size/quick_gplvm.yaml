# Profile quick's sizes of conf/embedding/gplvm.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Sized for a 2-core CPU (benchmarks/bench_gp.py): half the default iterations and inference steps, which the main job's
# 20 GP-LVM fits pay for, at about the same angle error on Table 2's fold 0 (compare with embedding.gplvm.iterations=300).
gplvm: {pca_dims: 16, latent_dims: 8, inducing_points: 64, iterations: 150, inference_steps: 25}
