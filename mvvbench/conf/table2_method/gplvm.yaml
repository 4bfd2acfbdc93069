# @package _global_
# Table 2 method GPLVM (eq. 14): a Bayesian GP-LVM over the joint space; options in conf/embedding/gplvm.yaml.
defaults:
  - override /embedding: gplvm
table2:
  method: GPLVM
  kind: embedding
  probabilistic: true
  rotations: true
