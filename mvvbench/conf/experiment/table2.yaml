# @package _global_
# Table 2 (sec. 4.3): pose estimation on Ballet (4 sequences train, 1 test); CNN1 (DA2) on ROM.
# `mvvbench run -m experiment=table2`: methods x the profile's two FC widths x dynamic threshold
# (representation.dynthresh.enabled). MEAN (floor) and ORACLE (ceiling) use no CNN1: their pose
# stage is computed once per threshold setting and shown in every FC column.
# Cross-validation: the sweep runs the profile's `experiment.ballet_folds` folds of sequences (5:
# leave one sequence out; the last fold tests on `turns`, the paper's split); `experiment.fold=paper`
# on the command line runs the paper's split alone. `table2_method=gp` runs one method (conf/table2_method/).
defaults:
  - override /table2_method: nn
experiment:
  table: table2
  # The methods the sweep runs (conf/table2_method/): the paper's, its floor and ceiling. The study
  # profile adds reg_ft, the paper's fine-tuning experiment (20 more CNN2 trainings, more than the
  # quick profile's 20 minutes allow), and vox (beyond the paper: docs/vox.md), which the quick
  # profile's main job runs at the paper's configuration only (conf/experiment/table2_vox.yaml).
  table2_methods: nn,ple,gp,gplvm,reg,mean,oracle
  cell_builder:
    _target_: mvvbench.experiments.table2.build_cell
hydra:
  sweeper:
    params:
      # The first axis varies slowest. Fold first and the widths and thresholds last, so that cells
      # side by side (main_job.sweep_jobs) train different CNN1s rather than wait for the same one.
      experiment.fold: range(0,${experiment.ballet_folds})
      table2_method: ${experiment.table2_methods}
      model.fc: ${train.fc_widths[0]},${train.fc_widths[1]}
      representation.dynthresh.enabled: false,true
