"""Import real captures: per-camera videos or image folders, calibration files, BVH ground truth."""
