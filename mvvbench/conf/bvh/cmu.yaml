# CMU Graphics Lab motion-capture database, cgspeed BVH conversion (e.g. 01_01.bvh):
# Y up, performer facing +Z at rest; lengths in CMU's ASF unit (1/0.45 inch = 0.05644 m).
# Extra file joints (LHipJoint, LowerBack, Neck, fingers, thumbs) are not mapped. A conversion
# without toe joints takes the foot's End Site as the toe. Format: mvvbench/skeleton/bvh_joint_maps.py's docstring.
up_axis: y
forward_axis: z
scale: 0.0564444
joints:
  hips: Hips
  spine: Spine
  chest: Spine1
  neck: Neck1
  head: Head
  left_shoulder: LeftShoulder
  left_upper_arm: LeftArm
  left_forearm: LeftForeArm
  left_hand: LeftHand
  right_shoulder: RightShoulder
  right_upper_arm: RightArm
  right_forearm: RightForeArm
  right_hand: RightHand
  left_upper_leg: LeftUpLeg
  left_leg: LeftLeg
  left_foot: LeftFoot
  left_toe: [LeftToeBase, {end_site: LeftFoot}]
  right_upper_leg: RightUpLeg
  right_leg: RightLeg
  right_foot: RightFoot
  right_toe: [RightToeBase, {end_site: RightFoot}]
