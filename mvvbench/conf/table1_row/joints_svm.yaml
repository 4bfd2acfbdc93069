# @package _global_
# Information ladder, ceiling: the SVM on the ground-truth joint positions (hips-relative, world axes).
defaults:
  - override /classifier: svm
  - override /augment: none
table1:
  row: JOINTS+SVM
  descriptor: JOINTS
  classifier: SVM
