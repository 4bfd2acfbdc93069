# @package _global_
# Table 1 row CNN1+DA2+SVM.
defaults:
  - override /classifier: svm
  - override /augment: da2
table1:
  row: CNN1+DA2+SVM
  descriptor: CNN1
  classifier: SVM
