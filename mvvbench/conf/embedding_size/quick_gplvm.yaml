# Profile quick's sizes of conf/embedding/gplvm.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Sized for a 2-core CPU: the main job fits 20 GP-LVMs. Chosen on development Ballet (seed 0, docs/protocol.md), FC 1K,
# DynThrs on, 5 folds, at 3d14433: iterations 75 / 100 / 150 give MPJPE 38.1 / 36.8 / 36.3 mm and angle error
# 3.65 / 3.51 / 3.53 deg. One fit (320 frames, FC 1K, 1 thread): 100 iterations 13.7 s, 75 9.7 s; 75 for make run's 20
# minutes, at 1.3 mm more than 100 (`mvvbench run -m experiment=table2 profile=quick
# data_dir=data_dev tracking_uri=sqlite:///dev.db table2_method=gplvm model.fc=1024 representation.dynthresh.enabled=true
# embedding.gplvm.iterations=75,100,150`).
gplvm: {pca_dims: 16, latent_dims: 8, inducing_points: 64, iterations: 75, inference_steps: 25}
