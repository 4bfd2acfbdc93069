# @package _global_
# Learning curve: Table 2's NN and REG (CNN2) cells fitted to fewer Ballet training frames. `mvvbench
# run -m experiment=learning_curve` runs methods x `learning_curve.strides` x the profile's
# `experiment.ballet_folds` folds of sequences, at the widest FC width (model.fc's default) with dynamic
# thresholding on; a cell of stride k fits its estimator to every k-th training frame
# (experiment.ballet_train_stride; the test sequence is whole). Its cells go to the MLflow experiment
# mvvbench-learning-curve (table `learning_curve`), never into Table 2's, and register no estimator.
# A stride-1 cell resolves the very stages of the Table 2 cell of its method and fold (the stage store):
# after Table 2 it costs nothing new. It reads Table 2's captures (data/ballet/, data/rom.mcap for NN's CNN1).
# One stride alone: `experiment.ballet_train_stride=4` on the command line.
defaults:
  - override /table2_method: reg
experiment:
  table: learning_curve
  cell_builder:
    _target_: mvvbench.experiments.learning_curve.build_cell
representation:
  dynthresh:
    enabled: true
tracking:
  log_models: none                # its models would be Table 2's methods fitted to less: none is registered
learning_curve:
  # The training strides swept: a cell of stride k keeps 1/k of the training frames. Powers of two nest
  # (every 8th frame is among every 4th), so each smaller training set is part of the next.
  strides: [8, 4, 2, 1]
hydra:
  sweeper:
    params:
      # REG first (slowest): cells side by side (main_job.sweep_jobs) train different CNN2s; the NN
      # cells after them share one CNN1 (Table 2's: trained once, on ROM).
      table2_method: reg,nn
      experiment.ballet_train_stride: ${mvvbench.values:${learning_curve.strides}}
      experiment.fold: range(0,${experiment.ballet_folds})
