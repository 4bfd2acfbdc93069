# @package _global_
# Table 1 row CNN1+DA2.
defaults:
  - override /augment: da2
table1:
  row: CNN1+DA2
  descriptor: CNN1
  classifier: softmax
