# @package _global_
# Profile "smoke". Each section belongs to one stage; edit only your own.
profile_name: smoke

# CNN1/CNN2 training (mvvbench.models.train): seconds on a CPU.
train:
  arch: small
  conv_widths: [8, 16, 16, 16, 16]
  fc_widths: [32, 64]       # the FC widths the studies compare at this profile (paper: 1K, 4K)
  norm: batch               # as the quick profile
  longitude_padding: circular
  dropout: 0.0
  epochs: 2
  cnn2_epochs: null
  batch_size: 32
  lr: 1.0e-3
  warmup_epochs: 0
  seed: 0
  optimizer: adamw          # adamw | sgd (momentum)
  momentum: 0.9             # sgd only
  weight_decay: 1.0e-4
  scheduler: cosine         # cosine | none
  accelerator: auto         # cpu here; cuda on a GPU machine, unchanged code
  devices: 1               # > 1: data-parallel over that many processes (needs strategy: ddp)
  strategy: auto            # auto (one process) | ddp (DDP ranks spawned per fit; gloo on CPU, NCCL on GPU)
  precision: 32-true
  deterministic: warn       # deterministic algorithms; warn (not fail) for ops CUDA lacks them for
  num_workers: 0            # loader processes (the joblib launcher has crashed with more)
  stats_frames: 2048        # frames sampled for the per-shell input standardisation
  cpu_threads: null         # torch CPU threads while training; null: torch's default
  enable_progress_bar: false

# Synthetic studio (mvvbench synth): seconds, for tests.
studio:
  image_width: 160
  image_height: 120
  jpeg_quality: 90
  workers: 0
  progress: false
  rom:
    performers: 3
    repetitions: 1
  ballet:
    frames_per_sequence: 12

# Experiments (mvvbench run, the main job): ROM 2 train / 1 test performers; Ballet 4 / 1 sequences.
experiment:
  rom_test_performers: 1
  ballet_test_sequences: 1
  rom_folds: 2                  # cross-validation folds over performers (the last one is the paper's split)
  ballet_folds: 2               # folds over the 5 Ballet sequences
  progress: false

# Volume stage (mvvbench.volume): spherical histogram size N; the rest is conf/representation/.
representation:
  histogram:
    bins: 32
