# @package _global_
# Profile "study": the quick profile's methods on data closer to the paper's sizes (paper: 25
# ROM performers, ~25k ROM frames, 9435 Ballet frames), sized for a 2-core CPU within two hours
# (`mvvbench profile=study` measured about 46 minutes of computing there; reports/study/).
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
  rom_test_performers: 5    # the paper's split
  rom_folds: 5
  ballet_folds: 5
