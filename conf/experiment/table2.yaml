# @package _global_
# Table 2 (sec. 4.3): pose estimation on Ballet (4 sequences train, 1 test); CNN1 (DA2) on ROM.
# `mvvbench run -m experiment=table2`: methods x the profile's two FC widths x dynamic threshold
# (representation.dynthresh.enabled).
experiment:
  table: table2
  cell_builder: mvvbench.experiments.table2:build_cell
hydra:
  sweeper:
    params:
      table2.method: NN,PLE,GP,GPLVM,REG
      model.fc: ${train.fc_widths[0]},${train.fc_widths[1]}
      representation.dynthresh.enabled: false,true
