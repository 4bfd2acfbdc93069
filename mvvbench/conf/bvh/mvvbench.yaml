# mvvbench's own BVH files (written by mvvbench.skeleton.bvh_writer.save_bvh): our 21 joint names,
# Y up, performer facing +Z, centimetres.
up_axis: y
forward_axis: z
unit: cm
joints:
  hips: hips
  spine: spine
  chest: chest
  neck: neck
  head: head
  left_shoulder: left_shoulder
  left_upper_arm: left_upper_arm
  left_forearm: left_forearm
  left_hand: left_hand
  right_shoulder: right_shoulder
  right_upper_arm: right_upper_arm
  right_forearm: right_forearm
  right_hand: right_hand
  left_upper_leg: left_upper_leg
  left_leg: left_leg
  left_foot: left_foot
  left_toe: left_toe
  right_upper_leg: right_upper_leg
  right_leg: right_leg
  right_foot: right_foot
  right_toe: right_toe
