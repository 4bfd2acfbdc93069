# @package _global_
# Table 2 method VOX (beyond the paper; docs/vox.md): a 3D encoder-decoder on the thresholded PVH's
# occupancy cube about the centroid (conf/representation/cube.yaml), per-joint 3D heatmaps and a
# soft-argmax to the 21 joint positions; rotations retargeted from them onto the performer's
# skeleton (mvvbench.models.vox.positions_to_rotations). Options in conf/vox/. No CNN1: one
# training per fold and threshold setting, shown in every FC column as MEAN and ORACLE are.
defaults:
  - override /representation: cube
table2:
  method: VOX
  kind: volumetric
  probabilistic: false
  rotations: true
