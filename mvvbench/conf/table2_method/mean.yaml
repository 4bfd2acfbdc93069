# @package _global_
# Table 2 method MEAN (floor): the mean training pose; no embedding.
table2:
  method: MEAN
  kind: floor
  probabilistic: false
  rotations: true
