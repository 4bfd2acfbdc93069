# @package _global_
# Table 2 method ORACLE (ceiling): the nearest true training pose, true yaw; no embedding.
table2:
  method: ORACLE
  kind: oracle
  probabilistic: false
  rotations: true
