# ROM: every performer holds 20 range-of-motion poses (Vicon-style, with left/right pairs), once
# per repetition, with per-repetition variation, facing roughly the front of the studio.
# Pose joints: [x, y, z] extrinsic Euler degrees about the parent's axes (rest: T-pose facing
# +Y, left towards -X, Z up), or a list of "axis degrees" steps applied in order.
name: rom
role: classification       # what the tables read it for: pose classes per frame, split by performer (Table 1; CNN1's training)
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
# Facing: each frame's yaw is uniform in [-spread, +spread] degrees about the front (yaw 0: the
# rest pose's +Y facing); 180 is uniform over the circle (the earlier captures' draw). The paper
# does not say how its performers faced, but its ROM is the Vicon range-of-motion routine, filmed
# in a studio (sec. 3.2.1), which a performer goes through facing roughly one way, turning a little
# between poses; and it trains CNN1 with DA1, a random longitude roll over [0, 2 pi), which would
# add nothing to captures that already faced every way. 30 deg: some tens of degrees.
facing_spread_deg: 30.0
# Left/right twins: `exact` makes right_X the exact mirror image of left_X on a symmetric body,
# which |DFT| along longitude cannot tell apart (it is blind to mirror images), capping DFT+SVM
# near 60% on 16 twin classes; kept for the robustness study. `natural`: as real performers make
# them. The paper's left/right variants are "much of the remaining limited confusion" (sec. 4.2),
# confusable but told apart, and its DFT baseline trails CNN1 (DA2) by only about 3%, which
# suggests its twins were not mirror images to |DFT| either. Natural twins add three things:
#  - each performer's body a little asymmetric: each left/right bone pair's lengths differ by a
#    relative N(0, bone_asymmetry) (adult long bones differ side to side by 1-3%);
#  - each performer's habit per side: each side of a mirrored pose held with its own fixed
#    rotation of about twin_asymmetry_deg per joint axis, on top of the repetitions'
#    variation_deg (a habit is steadier than the scatter between repetitions, so smaller);
#  - a dominant side (right with probability right_handed: about 9 in 10 people are
#    right-handed) holding each mirrored pose with the population's own dominant-side style, a
#    rotation of about dominance_deg per joint axis drawn once per dataset seed (the size of the
#    side-to-side differences in joint range of motion of healthy adults: a few degrees, up to
#    ten). Habits alone are mirror-symmetric across performers, so a classifier tested on unseen
#    performers cannot learn them; dominance is what most performers' two sides have
#    systematically unlike. 6 deg leaves the twins the main confusion of a mirror-blind
#    descriptor: on a proxy of DFT+SVM (|DFT| of histograms of points along the bones, an SVM,
#    25 performers x 5 repetitions, 5 folds over performers, development seed 0) the twin
#    classes' accuracy was 41% exact, 43% natural without dominance, 47% / 51% / 55% at 4 / 6 / 8 deg.
twins: natural            # natural | exact
bone_asymmetry: 0.02
twin_asymmetry_deg: 4.0
dominance_deg: 6.0
right_handed: 0.9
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
