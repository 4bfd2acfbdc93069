"""The 21-joint body: hierarchy, quaternions, forward kinematics, BVH in and out."""
