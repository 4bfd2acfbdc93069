# mvvbench features CAPTURE output=PATH [overrides]: spherical histograms of a whole capture.
defaults:
  - representation: spatial
  - train: default     # the profile below sets train sizes (and may pick conf/train/alexnet)
  - profile: quick
  - _self_

capture: ???          # path of the MCAP capture (the positional argument)
output: ???           # an .npz file, or a directory that receives one .npy per array
cache_dir: .mvvbench_cache
workers: auto         # processes over frames: auto (one per CPU core, one for short captures) or a number
executor: local       # where they run: local (processes on this machine) | ray (Ray actors; docs/scale_out.md)
ray:
  address: null       # null: a cluster of num_cpus on loopback for this call; host:port or auto: an existing one
  num_cpus: null      # that local cluster's CPUs (null: all of this machine's)
chunk_frames: 16      # frames per task handed to a worker
track: true          # log the capture's PVH fidelity to MLflow (experiment mvvbench-features)
tracking_uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///mlflow.db}
