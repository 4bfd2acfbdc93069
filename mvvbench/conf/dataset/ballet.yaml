# Ballet: 5 continuous sequences at 25 fps by one dancer, in the paper's 8 x 4 x 2 m volume,
# seen by 9 cameras on a ring at 2.5 m. Motion: procedural (default) or BVH recordings driving the
# synthetic dancer (motion.source: bvh; then `moves` and `sequences` are not used).
# Procedural motion is choreographed as ballet exercises are: a shared vocabulary of `moves`, each
# a cycle of keyframes from and back to the base pose (joints as in dataset/rom.yaml; `symmetric:
# true` mirrors left joints onto the right), `duration_s` long, with optional pirouettes (`turns`,
# signed: + counter-clockwise seen from above, between `turn_phases`). A sequence is a phrase of
# those moves, looped: each entry its own `tempo` (the move lasts duration_s / tempo; default 1)
# and `facing_deg` (from the sequence's facing, turned to during the entry's first quarter;
# default 0). The sequence travels along its ellipse (`travel_m` semi-axes, `travel_period_s`),
# facing along the path plus `facing_deg`, plus a promenade (`facing_period_s` seconds per full
# turn, signed; optional). The pirouettes or a promenade make every sequence face the whole circle
# within the quick profile's 3.2 s, as a dancer in a real capture faces many directions.
# Every move occurs in at least two sequences, so leaving any one sequence out (Table 2's folds)
# keeps every move in training, and the held-out sequence shows known moves in a new order, tempo
# and facing (tests/test_studio_ballet_coverage.py); every phrase opens with the preparation, as
# an exercise does (and the smoke profile's 12 frames hold only that). Moves last about a second,
# brisk for a class but so that each sequence's whole phrase fits the quick profile's 80 frames
# (3.2 s), which hold at least two of its slowest entry: a test sequence there shows whole moves.
name: ballet
role: estimation           # what the tables read it for: continuous sequences with ground truth, one capture each (Table 2)
frame_rate: 25.0
volume_min: [-4.0, -2.0, 0.0]
volume_max: [4.0, 2.0, 2.0]
rig:
  cameras: 9
  ring_radius_m: [7.5, 5.5]
  height_m: 2.5
  target: [0.0, 0.0, 1.0]
  angle_offset_deg: 0.0
  jitter_m: 0.05
  focal_px: auto
  fit_margin: 0.03
  distortion: [-0.04, 0.008, 0.0, 0.0, 0.0]
performers:
  height_m: [1.55, 1.72]
  bottom: {dress: 0.7, trousers: 0.3}
motion:
  source: procedural      # procedural | bvh
  bvh_files: []           # source=bvh: one sequence per file (named by its stem)
  joint_map: null         # a conf/bvh map name or YAML path; null picks one that fits
  start_s: 0.0            # skip this much of each recording
base_pose:                # bras bas and turned-out legs
  left_upper_arm: [0, -70, -15]
  right_upper_arm: [0, 70, 15]
  left_forearm: [0, 0, -20]
  right_forearm: [0, 0, 20]
  left_upper_leg: [0, 0, 30]
  right_upper_leg: [0, 0, -30]
moves:
  preparation:                  # each exercise opens with it: the arms lift from bras bas towards second and close
    duration_s: 0.5
    keyframes:
      - {phase: 0.0, joints: {}}
      - {phase: 0.5, symmetric: true, joints: {left_upper_arm: [0, -45, -25], left_forearm: [0, 0, -15]}}
  demi_plie:                    # knees bend over turned-out feet, arms to first
    duration_s: 0.7
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.5
        symmetric: true
        joints: {left_upper_leg: [10, 0, 35], left_leg: [-35, 0, 0], left_upper_arm: [0, -45, -55]}
  grand_plie:                   # down through demi-plie to the grand plie, heels lifting
    duration_s: 1.1
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.25
        symmetric: true
        joints: {left_upper_leg: [10, 0, 35], left_leg: [-35, 0, 0], left_upper_arm: [0, -45, -55]}
      - phase: 0.5
        symmetric: true
        joints: {left_upper_leg: [45, 0, 40], left_leg: [-80, 0, 0], left_foot: [35, 0, 0],
                 left_upper_arm: [0, -15, -15], left_forearm: [0, 0, -10]}
  releve:                       # up on the balls of the feet, arms to fifth
    duration_s: 0.7
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.5
        symmetric: true
        joints: {left_foot: [-45, 0, 0], left_upper_arm: [0, 75, -10], left_forearm: [0, 0, -15]}
  passe:                        # releve passe: retire on the left held, arms in first
    duration_s: 0.9
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.3
        joints: &retire {right_foot: [-40, 0, 0], left_upper_leg: [65, 0, 40], left_leg: [-110, 0, 0],
                         left_foot: [-35, 0, 0], left_upper_arm: [0, -45, -55], right_upper_arm: [0, 45, 55]}
      - {phase: 0.7, joints: *retire}
  port_de_bras:                 # arms through first to fifth with a lift of the chest, then a forward bend
    duration_s: 1.1
    keyframes:
      - {phase: 0.0, joints: {}}
      - {phase: 0.25, symmetric: true, joints: {left_upper_arm: [0, -40, -60], left_forearm: [0, 0, -25]}}
      - {phase: 0.5, symmetric: true, joints: {left_upper_arm: [0, 75, -15], spine: [10, 0, 0], chest: [8, 0, 0]}}
      - {phase: 0.75, symmetric: true, joints: {left_upper_arm: [0, -10, 0], spine: [-25, 0, 0], chest: [-20, 0, 0]}}
  arabesque:                    # the left leg lifts behind, left arm forward, held
    duration_s: 1.1
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.3
        joints: {left_upper_leg: [-75, 0, 10], left_foot: [-40, 0, 0], spine: [-15, 0, 0], chest: [-10, 0, 0],
                 left_upper_arm: ["z -90", "x 25"], right_upper_arm: [0, 0, 0], right_forearm: [0, 0, 0]}
      - phase: 0.7
        joints: {left_upper_leg: [-80, 0, 10], left_foot: [-40, 0, 0], spine: [-18, 0, 0], chest: [-10, 0, 0],
                 left_upper_arm: ["z -90", "x 30"], right_upper_arm: [0, 0, 0], right_forearm: [0, 0, 0]}
  pirouette:                    # preparation in plie, one turn en dehors in retire, landing in plie
    duration_s: 1.1
    turns: 1                    # at most ~30 deg a frame at 25 fps: 360 deg over 0.72 s, eased
    turn_phases: [0.2, 0.85]
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.1
        joints: &preparation {left_leg: [-30, 0, 0], right_leg: [-30, 0, 0], left_upper_arm: [0, -40, -60],
                              right_upper_arm: [0, 40, 60]}
      - phase: 0.2
        joints: &turning {right_foot: [-45, 0, 0], left_upper_leg: [70, 0, 45], left_leg: [-120, 0, 0],
                          left_foot: [-40, 0, 0], left_upper_arm: [0, -40, -60], right_upper_arm: [0, 40, 60]}
      - {phase: 0.85, joints: *turning}
      - {phase: 0.95, joints: *preparation}
# The five exercises; their names are the leave-one-out folds' (`turns` is the paper's test split).
sequences:
  - name: plie
    travel_m: [0.0, 0.0]
    travel_period_s: 20.0
    facing_deg: 0.0
    facing_period_s: 3.2
    moves:
      - {move: preparation}
      - {move: demi_plie}
      - {move: grand_plie, tempo: 1.05}
      - {move: port_de_bras, tempo: 1.2, facing_deg: 45}
  - name: arabesque
    travel_m: [2.5, 1.0]
    travel_period_s: 24.0
    facing_deg: 0.0
    facing_period_s: -3.0
    moves:
      - {move: preparation}
      - {move: arabesque}
      - {move: grand_plie, tempo: 1.1, facing_deg: -45}
      - {move: demi_plie, tempo: 1.2, facing_deg: -90}
  - name: releve
    travel_m: [1.5, 0.6]
    travel_period_s: 18.0
    facing_deg: 0.0
    moves:
      - {move: preparation}
      - {move: releve}
      - {move: passe, tempo: 1.1, facing_deg: 45}
      - {move: pirouette, facing_deg: -45}
  - name: port_de_bras
    travel_m: [0.6, 0.3]
    travel_period_s: 30.0
    facing_deg: 0.0
    facing_period_s: -3.0
    moves:
      - {move: preparation}
      - {move: port_de_bras}
      - {move: arabesque, tempo: 1.15, facing_deg: 45}
      - {move: releve, tempo: 1.1}
  - name: turns
    travel_m: [3.0, 1.2]
    travel_period_s: 15.0
    facing_deg: 0.0
    moves:
      - {move: preparation}
      - {move: demi_plie, tempo: 1.2}
      - {move: pirouette}
      - {move: passe, tempo: 0.9, facing_deg: -45}
