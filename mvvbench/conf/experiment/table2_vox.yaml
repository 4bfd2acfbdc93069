# @package _global_
# `mvvbench run -m experiment=table2_vox`: Table 2's VOX row (conf/table2_method/vox.yaml, beyond the
# paper: docs/vox.md) alone, at the paper's configuration: DynThrs on, both FC columns (one training
# per fold serves both), every fold. Its cells are Table 2's (same experiment in MLflow, same
# report). The quick profile's main job runs it after Table 2 (main_job.table2_vox) rather than
# VOX at both thresholds inside Table 2's sweep: that would be 5 more trainings, past the 20 minutes
# `make run` is meant for. `representation.dynthresh.enabled=false,true` on the command line runs both.
defaults:
  - table2
  - _self_
hydra:
  sweeper:
    params:
      table2_method: vox
      representation.dynthresh.enabled: "true"
