"""Skeleton and clip arrays, rotations, forward kinematics and BVH I/O."""
