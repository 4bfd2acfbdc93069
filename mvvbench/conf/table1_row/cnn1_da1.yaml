# @package _global_
# Table 1 row CNN1+DA1.
defaults:
  - override /augment: da1
table1:
  row: CNN1+DA1
  descriptor: CNN1
  classifier: softmax
