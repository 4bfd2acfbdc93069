# @package _global_
# Profile "quick". Each section belongs to one stage; edit only your own.
profile_name: quick

# CNN1/CNN2 sizes (CNN1 on the ROM capture, CNN2 on the Ballet training sequences) for a 2-core CPU;
# every other training setting is conf/train/default.yaml's.
train:
  arch: small
  conv_widths: null         # the small arch's quarter-width convs
  fc_widths: [256, 1024]    # the paper's 1K and 4K, scaled down by 4 as the convs are
  epochs: 30                # CNN1 on development ROM (seed 0, quick, 800 training / 160 held-out frames; measured at
                            # 3d14433 with `benchmarks/bench_training.py fit --network cnn1 --features <its features>
                            # train.epochs=N`): 20 epochs 86% training accuracy, 63.1% held-out (MAP 73.3); 30: 96.0%,
                            # 68.8% (78.1); 40: 98.3%, 66.3% (77.2). 30 is as good held out at 3/4 of 40's time
  cnn2_epochs: 20           # CNN2 (~320 Ballet frames, 20 trainings in the main job): at 320 frames a batch of 64 is 5
  batch_size: 64            # optimiser steps an epoch, and CNN2 was step-starved. Development Ballet (seed 0, FC 1K, turns
  cnn2_batch_size: 16       # held out; `benchmarks/bench_training.py fit --network cnn2 train.batch_size=B train.cnn2_epochs=E`
                            # at 38d5984 and at this commit), training / held-out MPJPE and fit seconds: batch 64: 10 epochs
                            # 61 / 61 mm (7 s), 30: 32 / 29 (21 s), 40: 27 / 27 (28 s), 120: 15 / 18 (92 s); batch 32, 30: 25 / 25
                            # (23 s); batch 16: 20 epochs 24 / 23 (20 s), 30: 19 / 21 (28 s), 40: 18 / 20 (39 s), 60: 15 / 18 (60 s);
                            # batch 8, 20: 21 / 22 (29 s). Batch 16 for 20 epochs costs what batch 64 for 30 did and comes within
                            # 5 mm of where 60 epochs level off (make run's 20 minutes buy no more)

# Synthetic studio (mvvbench synth): ROM 960 frames x 8 views at 320x240 and Ballet 5 x 80 frames x
# 9 views at 640x480; the target is both within 2 minutes on 2 CPU cores, which
# `benchmarks/bench_synth.py --profile quick` measures.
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
    # pixel wide, and the thresholded PVH fits the body worse (compared at 228955b; the command was
    # not kept). At 640 x 480 its IoU with the body is 0.62-0.65 with DynThrs on (the committed
    # reports/index.md, front-end fidelity: runs at 38d5984 by `make run`).
    image_width: 640
    image_height: 480

# Experiments (mvvbench run, the main job): ROM 10 train / 2 test performers; Ballet 4 / 1 sequences.
experiment:
  rom_test_performers: 2
  ballet_test_sequences: 1
  rom_folds: 5                  # cross-validation folds over performers (the last one is the paper's split)
  train_seeds: 1                # one CNN1 seed per fold: three seeds (30 trainings) would take Table 1 alone
                                # past the 20 minutes `make run` is meant for; the study profile trains three
  ballet_folds: 5               # folds over the 5 Ballet sequences (leave one out)
  progress: true

# Volume stage (mvvbench.volume): spherical histogram size N; the rest is conf/representation/.
representation:
  histogram:
    bins: 64
