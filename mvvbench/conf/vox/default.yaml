# VOX (mvvbench.models.vox, trained by mvvbench.models.vox_training.fit_vox): a 3D encoder-decoder on
# the occupancy cube (conf/representation/cube.yaml), per-joint 3D heatmaps, soft-argmax to positions
# relative to the centroid. The seed, threads and where it runs are conf/train/default.yaml's.
# Sized for the quick profile on CPU; the paper profile's vox section is the GPU variant (same code).
# Measured with benchmarks/bench_vox.py fit on the seed-0 quick Ballet captures (320 training frames,
# turns held out, S = 16, 1 thread, 2 shared cores): these settings reach 37.4 mm held-out MPJPE in
# 38 s of CPU (mean pose: 157.7 mm); 30 epochs 31.3 mm in 81 s; 10 epochs 49.8 mm in 29 s.
channels: [8, 16, 32]     # widths of the levels at S, S/2, S/4 (S = representation.cube.side). [4, 8, 16]:
                          # 48 mm where these give 38 (15 epochs, plain loop)
heatmap_stride: 2         # 2: heatmaps at S/2, 1: at S. At S = 16: 38 mm either way (15 epochs), /2 at 1.7x
                          # the training rate
rotation_head: false      # true: also regress the 21 local rotations (6D). Measured: 10.9 deg and positions
                          # worsened to 52.8 mm, where positions_to_rotations on this model's positions gives
                          # 7.85 deg (mean pose 11.7 deg; the truth's own positions 2.66 deg)
rotation_weight: 1.0      # rotation loss (squared Frobenius distance, dimensionless) beside MPJPE (metres)
heatmap_weight: 0.1       # cross entropy (nats) of each heatmap against a Gaussian at its joint, beside MPJPE:
                          # the soft-argmax alone sat at the mean pose for the first ~8 epochs
heatmap_sigma: 1.0        # that Gaussian's standard deviation, heatmap cells
epochs: 15
batch_size: 4             # small batches: more steps per CPU second (batch 8: 53 mm, 4: 38 mm at 15 epochs)
optimizer: adamw          # adamw | sgd
lr: 3.0e-3
momentum: 0.9             # sgd only
weight_decay: 1.0e-4
scheduler: none           # none | cosine (cosine decays before the fit leaves the mean pose: 43 mm at 15 epochs)
warmup_epochs: 0
yaw_deg: 180.0            # augmentation: per frame a yaw uniform in [-yaw_deg, yaw_deg] degrees about +Z
                          # through the centroid, applied to the cube, the positions and the root rotation
