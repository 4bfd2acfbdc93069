# Ballet: 5 continuous sequences at 25 fps by one dancer, in the paper's 8 x 4 x 2 m volume,
# seen by 9 cameras on a ring at 2.5 m. Motion: procedural keyframe cycles (default) or BVH
# recordings driving the synthetic dancer (motion.source: bvh).
# Keyframe joints: as in dataset/rom.yaml; `symmetric: true` mirrors left joints onto the right.
# Facing: along the travel ellipse, plus `facing_deg`, plus a promenade (`facing_period_s`
# seconds per full turn, signed: + counter-clockwise seen from above), plus pirouettes
# (`turns_per_cycle` between `turn_phases`). The promenades make every sequence face the whole
# circle within 3.2 s (the quick profile's 80 frames), as a dancer in a real capture faces many
# directions; the demi-plie and the releve passe give the pirouettes' preparation and retire
# near neighbours in other sequences, as in a ballet class.
name: ballet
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
sequences:
  - name: plie
    cycle_s: 4.0
    travel_m: [0.0, 0.0]
    travel_period_s: 20.0
    facing_deg: 0.0
    facing_period_s: 3.2
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.25              # demi-plie, arms in first
        symmetric: true
        joints: {left_upper_leg: [10, 0, 35], left_leg: [-35, 0, 0], left_upper_arm: [0, -45, -55]}
      - {phase: 0.5, joints: {}}
      - phase: 0.75              # grand plie
        symmetric: true
        joints: {left_upper_leg: [45, 0, 40], left_leg: [-80, 0, 0], left_foot: [35, 0, 0],
                 left_upper_arm: [0, -15, -15], left_forearm: [0, 0, -10]}
  - name: arabesque
    cycle_s: 5.0
    travel_m: [2.5, 1.0]
    travel_period_s: 24.0
    facing_deg: 0.0
    facing_period_s: -3.0
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.35
        joints: {left_upper_leg: [-75, 0, 10], left_foot: [-40, 0, 0], spine: [-15, 0, 0], chest: [-10, 0, 0],
                 left_upper_arm: ["z -90", "x 25"], right_upper_arm: [0, 0, 0], right_forearm: [0, 0, 0]}
      - phase: 0.7
        joints: {left_upper_leg: [-80, 0, 10], left_foot: [-40, 0, 0], spine: [-18, 0, 0], chest: [-10, 0, 0],
                 left_upper_arm: ["z -90", "x 30"], right_upper_arm: [0, 0, 0], right_forearm: [0, 0, 0]}
  - name: releve
    cycle_s: 3.0
    travel_m: [1.5, 0.6]
    travel_period_s: 18.0
    facing_deg: 0.0
    facing_period_s: 3.2
    keyframes:
      - {phase: 0.0, joints: {}}
      - phase: 0.25
        symmetric: true
        joints: {left_foot: [-45, 0, 0], left_upper_arm: [0, 75, -10], left_forearm: [0, 0, -15]}
      - {phase: 0.5, joints: {}}
      - phase: 0.75              # releve passe: retire on the left, arms in first
        joints: {right_foot: [-40, 0, 0], left_upper_leg: [65, 0, 40], left_leg: [-110, 0, 0],
                 left_foot: [-35, 0, 0], left_upper_arm: [0, -45, -55], right_upper_arm: [0, 45, 55]}
  - name: port_de_bras
    cycle_s: 6.0
    travel_m: [0.6, 0.3]
    travel_period_s: 30.0
    facing_deg: 0.0
    facing_period_s: -3.0
    keyframes:
      - {phase: 0.0, joints: {}}
      - {phase: 0.25, symmetric: true, joints: {left_upper_arm: [0, -40, -60], left_forearm: [0, 0, -25]}}
      - {phase: 0.5, symmetric: true, joints: {left_upper_arm: [0, 75, -15], spine: [10, 0, 0], chest: [8, 0, 0]}}
      - {phase: 0.75, symmetric: true, joints: {left_upper_arm: [0, -10, 0], spine: [-25, 0, 0], chest: [-20, 0, 0]}}
  - name: turns
    cycle_s: 3.0
    travel_m: [3.0, 1.2]
    travel_period_s: 15.0
    facing_deg: 0.0
    turns_per_cycle: 2
    turn_phases: [0.25, 0.75]
    keyframes:
      - {phase: 0.0, joints: {left_leg: [-30, 0, 0], right_leg: [-30, 0, 0], left_upper_arm: [0, -40, -60],
                              right_upper_arm: [0, 40, 60]}}
      - phase: 0.25
        joints: &retire {right_foot: [-45, 0, 0], left_upper_leg: [70, 0, 45], left_leg: [-120, 0, 0],
                         left_foot: [-40, 0, 0], left_upper_arm: [0, -40, -60], right_upper_arm: [0, 40, 60]}
      - {phase: 0.75, joints: *retire}
