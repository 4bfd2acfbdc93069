# @package _global_
# Table 2 method PLE (sec. 3.3.2): geodesic neighbours on a kNN graph; options in conf/embedding/ple.yaml.
defaults:
  - override /embedding: ple
table2:
  method: PLE
  kind: embedding
  probabilistic: false
  rotations: true
