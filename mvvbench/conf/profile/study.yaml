# @package _global_
# Profile "study": the quick profile's methods on data closer to the paper's sizes (paper: 25 ROM
# performers, ~25k ROM frames, 9435 Ballet frames) with the paper's FC widths, meant for a 2-core CPU
# within two hours, and over them: timed in a fresh clone at f4bf79a (`make venv && time .venv/bin/mvvbench
# profile=study`, this 2-core machine), synthesis 93 s, Table 1's sweep 3691 s, Table 2's 4340 s (its 40
# CNN2s of REG and REG+FT about 175 s each with 3 cells side by side, the estimate below's 80 CPU s was low),
# 2.26 h before the learning curve and the robustness study, whose times are still unmeasured.
#
# The sizes below come from an estimate (at 78eb132, on this 2-core machine, 1 thread, development
# captures): per-stage CPU seconds of the quick main job at 555bdea (its stage store's events), scaled
# by frames, and the cost of the paper's 4K layers measured with benchmarks/bench_training.py fit
# (3 CNN1 epochs on 800 ROM frames: FC 1K 5.7 s, 4K 20.0 s, x3.5; 5 CNN2 epochs on 320 Ballet frames at
# batch 16: 1K 6.7 s, 4K 35.6 s, x5.3). At the previous sizes (25 x 5 ROM = 2500 frames, 250 Ballet
# frames a sequence) the study would take about 5.7 hours: Table 1's 30 CNN1s at 4K ~15,000 CPU s,
# REG and REG+FT ~10,600, the robustness study's 36 CNN1s at 4K ~5,800, the rest ~9,500. At these:
#   Table 1's CNN1s (30 at 4K, 800 training frames)          ~6,000 CPU s
#   REG and REG+FT (20 + 20 CNN2s, 600 training frames)      ~3,200
#   robustness (36 CNN1s at FC 1K, robustness.fc below)       ~1,600
#   learning curve (15 CNN2s on 1/8 .. 1/2 at 4K)             ~1,200
#   VOX3D (15), VOX (10), Table 2's CNN1s (3)                 ~2,000
#   embeddings, SVMs, features, synthesis                     ~2,000
# about 16,000 CPU s: 2.2 hours on 2 cores; measured, Tables 1 and 2 alone take 2.26 h (above).
defaults:
  - quick
  - _self_

profile_name: study

train:
  fc_widths: [1024, 4096]   # the paper's FC widths (sec. 3.2), on the quick profile's quarter-width convs

studio:
  rom:
    performers: 25          # the paper's 20 train / 5 test performers
    repetitions: 2          # 25 x 2 x 20 = 1000 ROM frames (5: 2500, and Table 1's 4K CNN1s alone ~4 hours)
  ballet:
    frames_per_sequence: 150  # 6 s per sequence at 25 fps, 750 Ballet frames (quick: 80)

experiment:
  table2_methods: nn,ple,gp,gplvm,reg,reg_ft,mean,oracle,vox  # with the paper's fine-tuning row (REG+FT)
  train_seeds: 3            # Table 1: three CNN1 seeds per fold, averaged within the fold
  rom_test_performers: 5    # the paper's split
  rom_folds: 5
  ballet_folds: 5

# The robustness study (conf/experiment/robustness.yaml) after the two tables, sized to add less
# than the tables take. Each of its 6 settings costs a ROM capture's synthesis and its spatial and
# DFT features, and per fold the CNN1s of CNN1+DA2 and CNN1+DA1 and the four SVM rows; time grows
# with the frames and the folds, and 5 folds over the study's own ROM would take it past the budget (per-stage CPU times were taken at 987f5ab, on this 2-core machine,
# with a command that was not kept: time `mvvbench run -m experiment=robustness profile=study`
# before relying on a figure). Hence 10 x 4 (800 frames) and the first 3 of the 5 folds (each holds
# out 2 performers and trains on 8, 4/5 of them as in Table 1's cells).
# The learning curve (conf/experiment/learning_curve.yaml) after Table 2: NN and REG at the widest FC,
# DynThrs on, at 1/8, 1/4, 1/2 and all of the ~600 training frames, 5 folds. Its stride-1 cells are
# Table 2's stages; the new work per fold is three CNN2 trainings on 1/8 + 1/4 + 1/2 of the frames (at a
# fixed epoch count, time ~ frames: 7/8 of one of Table 2's 4K REG trainings) and NN's facing and
# embedding stages on as many frames. Not yet timed on its own.
main_job:
  table2_vox: false         # VOX is in Table 2's sweep here, at both thresholds
  learning_curve: true
  robustness: true
robustness:
  rom:
    performers: 10
    repetitions: 4
  folds: 3
  fc: 1024                  # the paper's 1K: its cells compare capture settings with each other; at 4K its
                            # 36 CNN1s would cost 3.5x (above)
