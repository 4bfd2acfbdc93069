# @package _global_
# Table 2 (sec. 4.3): pose estimation on Ballet (4 sequences train, 1 test); CNN1 (DA2) on ROM.
# `mvvbench run -m experiment=table2`: methods x the profile's two FC widths x dynamic threshold
# (representation.dynthresh.enabled). MEAN (floor) and ORACLE (ceiling) use no CNN1: their pose
# stage is computed once per threshold setting and shown in every FC column.
# Cross-validation: add `experiment.fold=0,1,2,3,4` (leave one sequence out; default `paper`).
experiment:
  table: table2
  cell_builder: mvvbench.experiments.table2:build_cell
hydra:
  sweeper:
    params:
      table2.method: NN,PLE,GP,GPLVM,REG,MEAN,ORACLE
      model.fc: ${train.fc_widths[0]},${train.fc_widths[1]}
      representation.dynthresh.enabled: false,true
