# ROM: every performer holds 20 range-of-motion poses (Vicon-style, with left/right mirrored
# pairs), once per repetition, with per-repetition variation and a random facing.
# Pose joints: [x, y, z] extrinsic Euler degrees about the parent's axes (rest: T-pose facing
# +Y, left towards -X, Z up), or a list of "axis degrees" steps applied in order.
name: rom
frame_rate: 25.0
volume_min: [-1.25, -1.25, 0.0]
volume_max: [1.25, 1.25, 2.3]
rig:
  cameras: 8
  ring_radius_m: [4.5, 4.5]
  height_m: 2.5
  target: [0.0, 0.0, 1.0]
  angle_offset_deg: 0.0
  jitter_m: 0.05
  focal_px: auto        # or pixels at 1920 wide, scaled with the image width
  fit_margin: 0.04
  distortion: [-0.05, 0.01, 0.0, 0.0, 0.0]
placement_jitter_m: 0.25  # root xy, uniform in +-this about the volume centre
variation_deg: 7.0        # per-repetition random rotation of every joint
performers: null          # overrides of the `performers` config for this dataset
base_pose:                # joints a pose does not name: arms relaxed by the sides
  left_upper_arm: [0, -75, 0]
  right_upper_arm: [0, 75, 0]
poses:
  - name: t_pose
    joints: {left_upper_arm: [0, 0, 0], right_upper_arm: [0, 0, 0]}
  - name: arms_overhead
    joints: {left_upper_arm: [0, 80, 0], right_upper_arm: [0, -80, 0]}
  - name: shoulder_flexion
    mirror: true
    joints: {left_upper_arm: ["z -90", "x 50"]}
  - name: elbow_flexion
    mirror: true
    joints: {left_upper_arm: [0, 0, 0], left_forearm: [0, 100, 0]}
  - name: arm_cross
    mirror: true
    joints: {left_upper_arm: ["z -130"], left_forearm: [0, 0, -30]}
  - name: torso_twist
    mirror: true
    joints: {spine: [0, 0, 25], chest: [0, 0, 25]}
  - name: side_bend
    mirror: true
    joints: {spine: [0, -15, 0], chest: [0, -20, 0], right_upper_arm: [0, -80, 0]}
  - name: bend_forward
    joints: {spine: [-35, 0, 0], chest: [-30, 0, 0]}
  - name: squat
    joints: {left_upper_leg: [95, 0, 0], right_upper_leg: [95, 0, 0], left_leg: [-105, 0, 0],
             right_leg: [-105, 0, 0], spine: [-25, 0, 0], left_upper_arm: [0, 0, -90], right_upper_arm: [0, 0, 90]}
  - name: knee_raise
    mirror: true
    joints: {left_upper_leg: [90, 0, 0], left_leg: [-90, 0, 0]}
  - name: leg_side
    mirror: true
    joints: {left_upper_leg: [0, 40, 0]}
  - name: lunge
    mirror: true
    joints: {left_upper_leg: [60, 0, 0], left_leg: [-60, 0, 0], right_upper_leg: [-25, 0, 0]}
