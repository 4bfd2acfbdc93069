# Profile quick's sizes of conf/embedding/gplvm.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Sized for a 2-core CPU (benchmarks/bench_gp.py). 150 iterations and 25 inference steps fit in ~6 s of CPU rather than ~13 s
# (x 20 fits in the main job); on Table 2's fold 0 (GPLVM, FC 1K, dynamic threshold on) the angle error was 17.1 deg against 16.8 deg at 300 / 50.
gplvm: {pca_dims: 16, latent_dims: 8, inducing_points: 64, iterations: 150, inference_steps: 25}
