# @package _global_
# Table 2 method GP (eq. 15): GP regression descriptors -> quaternions; options in conf/embedding/gp.yaml.
defaults:
  - override /embedding: gp
table2:
  method: GP
  kind: embedding
  probabilistic: true
  rotations: true
