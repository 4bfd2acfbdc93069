# @package _global_
# Table 2 method NN (sec. 3.3.1): the pose of the nearest training descriptor; options in conf/embedding/nn.yaml.
defaults:
  - override /embedding: nn
table2:
  method: NN
  kind: embedding
  probabilistic: false
  rotations: true
