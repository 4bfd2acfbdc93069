# @package _global_
# Profile "study": the quick profile's methods on data closer to the paper's sizes (paper: 25
# ROM performers, ~25k ROM frames, 9435 Ballet frames), sized for a 2-core CPU within two hours.
# Measured at 41b2246 with `mvvbench profile=study`: about 46 minutes of computing there for the two
# tables (reports/study/), before this profile gained the paper's FC widths, three CNN1 seeds,
# REG+FT, the robustness study and the learning curve (below); not timed since.
# Everything not named here is the quick profile's.
defaults:
  - quick
  - _self_

profile_name: study

train:
  fc_widths: [1024, 4096]   # the paper's FC widths (sec. 3.2), on the quick profile's quarter-width convs

studio:
  rom:
    performers: 25          # the paper's 20 train / 5 test performers
    repetitions: 5          # 25 x 5 x 20 = 2500 ROM frames
  ballet:
    frames_per_sequence: 250  # 10 s per sequence at 25 fps, 1250 Ballet frames

experiment:
  table2_methods: nn,ple,gp,gplvm,reg,reg_ft,mean,oracle,vox  # with the paper's fine-tuning row (REG+FT)
  train_seeds: 3            # Table 1: three CNN1 seeds per fold, averaged within the fold
  rom_test_performers: 5    # the paper's split
  rom_folds: 5
  ballet_folds: 5

# The robustness study (conf/experiment/robustness.yaml) after the two tables, sized to add less
# than the tables take. Each of its 6 settings costs a ROM capture's synthesis and its spatial and
# DFT features, and per fold the CNN1s of CNN1+DA2 and CNN1+DA1 and the four SVM rows; time grows
# with the frames, and the study's own 25 x 5 ROM (2.6x the quick profile's frames) over 5 folds
# would take it past the budget (per-stage CPU times were taken at 987f5ab, on this 2-core machine,
# with a command that was not kept: time `mvvbench run -m experiment=robustness profile=study`
# before relying on a figure). Hence 10 x 4 (800 frames) and the first 3 of the 5 folds (each holds
# out 2 performers and trains on 8, 4/5 of them as in Table 1's cells).
# The learning curve (conf/experiment/learning_curve.yaml) after Table 2: NN and REG at the widest FC,
# DynThrs on, at 1/8, 1/4, 1/2 and all of the ~1000 training frames, 5 folds. Its stride-1 cells are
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
