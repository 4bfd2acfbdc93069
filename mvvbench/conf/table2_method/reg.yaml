# @package _global_
# Table 2 method REG: CNN2 regresses the pose (conf/model/cnn2.yaml); no embedding.
table2:
  method: REG
  kind: regression
  probabilistic: false
  rotations: false
