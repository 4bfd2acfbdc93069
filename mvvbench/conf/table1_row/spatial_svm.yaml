# @package _global_
# Information ladder: the SVM on the spatial spherical histograms themselves (no DFT, no CNN).
defaults:
  - override /classifier: svm
  - override /augment: none
table1:
  row: SPATIAL+SVM
  descriptor: SPATIAL
  classifier: SVM
