# `mvvbench run experiment=table1|table2 [-m]`: one table cell per job, a sweep per table.
# The experiment file picks the table and carries its sweep; the profile sizes everything.
defaults:
  - _self_
  - experiment: null
  - profile: quick

# MLflow store (docs/tracking.md); MLFLOW_TRACKING_URI wins over the default, an override over both.
tracking_uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///mlflow.db}
# Content-addressed stage store (features, CNN1, descriptors, SVM, embeddings, CNN2, evaluation).
cache_dir: .mvvbench_cache
# Captures written by `mvvbench synth` (the main job writes them here).
data_dir: data

experiment:
  table: null
  cell_builder: null  # module:function building the cell (the experiment file sets it)

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    sweep_tracking:
      _target_: mvvbench.experiments.callbacks.SweepTracking
