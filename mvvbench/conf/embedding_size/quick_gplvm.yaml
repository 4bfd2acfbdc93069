# Profile quick's sizes of conf/embedding/gplvm.yaml (composed by run.yaml as embedding_size@embedding: ${profile}_${embedding}).
# Sized for a 2-core CPU: the main job fits 20 GP-LVMs. Chosen on development Ballet (seed 0, docs/protocol.md), FC 1K,
# DynThrs on, 5 folds, at 3d14433: iterations 75 / 100 / 150 give MPJPE 38.1 / 36.8 / 36.3 mm and angle error
# 3.65 / 3.51 / 3.53 deg; 100 costs 2/3 of 150's fit for 0.5 mm (`mvvbench run -m experiment=table2 profile=quick
# data_dir=data_dev tracking_uri=sqlite:///dev.db table2_method=gplvm model.fc=1024 representation.dynthresh.enabled=true
# embedding.gplvm.iterations=75,100,150`).
gplvm: {pca_dims: 16, latent_dims: 8, inducing_points: 64, iterations: 100, inference_steps: 25}
