# Biovision-style names (Hips, Ab, Chest, Left/RightCollar, ...Shoulder, ...Elbow, ...Wrist,
# ...Hip, ...Knee, ...Ankle, ...Toes), e.g. assimp's Boxing_Toes.bvh: Y up, facing +Z, centimetres.
up_axis: y
forward_axis: z
unit: cm
joints:
  hips: Hips
  spine: Ab
  chest: Chest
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
  left_toe: LeftToes
  right_upper_leg: RightHip
  right_leg: RightKnee
  right_foot: RightAnkle
  right_toe: RightToes
