# @package _global_
# Table 1 (sec. 4.2): pose classification on ROM, split by performer.
# `mvvbench run -m experiment=table1` runs the four rows; add axes on the command line
# (e.g. `model.fc=1024,4096`).
defaults:
  - override /table1_row: cnn1_da2_svm
experiment:
  table: table1
  cell_builder: mvvbench.experiments.table1:build_cell
hydra:
  sweeper:
    params:
      table1_row: dft_svm,cnn1_da1,cnn1_da2,cnn1_da2_svm
