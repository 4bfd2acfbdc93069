# @package _global_
# Profile "quick". Each section belongs to one stage; edit only your own.
profile_name: quick

# CNN1/CNN2 training (mvvbench.models.train): CNN1 on the ROM capture, CNN2 on the Ballet training
# sequences, sized for a 2-core CPU (benchmarks/bench_training.py measures the rate).
train:
  arch: small
  conv_widths: null         # the small arch's quarter-width convs
  fc_widths: [256, 1024]    # the paper's 1K and 4K, scaled down by 4 as the convs are
  # On ~800 ROM frames the paper's LRN + dropout 0.5 reached 61% training accuracy in 30 epochs
  # (underfit); batch norm, no dropout and wrapping longitude reach 96-97% in 40
  # (benchmarks/bench_training.py fit).
  norm: batch               # lrn | batch
  longitude_padding: circular  # zeros | circular
  dropout: 0.0
  epochs: 40                # CNN1
  cnn2_epochs: 10           # CNN2 (~320 Ballet frames; 20 trainings in the main job): at 15 epochs training MPJPE was 37-42 mm against the mean pose's 176-195 mm
  batch_size: 64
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
  enable_progress_bar: true

# Synthetic studio (mvvbench synth): ROM 960 frames x 8 views at 320x240 and Ballet 5 x 80 frames x
# 9 views at 640x480, both within 2 minutes on 2 CPU cores.
studio:
  image_width: 320
  image_height: 240
  jpeg_quality: 90
  workers: auto
  progress: true
  rom:
    performers: 12
    repetitions: 4
  ballet:
    frames_per_sequence: 80
    # The 8 x 4 x 2 m Ballet volume needs the pixels: at 320 x 240 a far 5 cm voxel is under a
    # pixel wide and the thresholded PVH keeps IoU 0.46 with the body; at 640 x 480, 0.63.
    image_width: 640
    image_height: 480

# Experiments (mvvbench run, the main job): ROM 10 train / 2 test performers; Ballet 4 / 1 sequences.
experiment:
  rom_test_performers: 2
  ballet_test_sequences: 1
  rom_folds: 5                  # cross-validation folds over performers (the last one is the paper's split)
  ballet_folds: 5               # folds over the 5 Ballet sequences (leave one out)
  progress: true

# Volume stage (mvvbench.volume): spherical histogram size N; the rest is conf/representation/.
representation:
  histogram:
    bins: 64
