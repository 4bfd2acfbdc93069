# @package _global_
# Table 1 row DFT+SVM.
defaults:
  - override /classifier: svm
  - override /augment: none
  - override /representation: dft
table1:
  row: DFT+SVM
  descriptor: DFT
  classifier: SVM
