# Biovision-style names (Hips, Ab, Chest, Left/RightCollar, ...Shoulder, ...Elbow, ...Wrist,
# ...Hip, ...Knee, ...Ankle, ...Toes), e.g. assimp's Boxing_Toes.bvh: Y up, facing +Z, centimetres.
# Also fits the variants: two chest joints (Chest, Chest2: the upper one, where neck and collars
# branch, is our chest, the lower one our spine), no Ab (spine then placed between hips and chest),
# no toe joints (the ankle's End Site is the toe). Format: mvvbench/skeleton/bvh_joint_maps.py's docstring.
up_axis: y
forward_axis: z
unit: cm
joints:
  hips: Hips
  spine: [Ab, Chest]
  chest: [Chest2, Chest]
  neck: Neck
  head: Head
  left_shoulder: LeftCollar
  left_upper_arm: LeftShoulder
  left_forearm: LeftElbow
  left_hand: LeftWrist
  right_shoulder: RightCollar
  right_upper_arm: RightShoulder
  right_forearm: RightElbow
  right_hand: RightWrist
  left_upper_leg: LeftHip
  left_leg: LeftKnee
  left_foot: LeftAnkle
  left_toe: [LeftToes, {end_site: LeftAnkle}]
  right_upper_leg: RightHip
  right_leg: RightKnee
  right_foot: RightAnkle
  right_toe: [RightToes, {end_site: RightAnkle}]
optional: [spine]
