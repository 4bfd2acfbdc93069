# @package _global_
# Table 2 row REG+FT: REG with CNN2's trunk started from the ROM CNN1 of the same FC width and
# threshold (the paper's fine-tuning experiment, sec. 4.3: "negligible difference in final accuracy").
table2:
  method: REG+FT
  kind: regression
  probabilistic: false
  rotations: false
regression_model:
  init_from_cnn1: true
