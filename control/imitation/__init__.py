"""Executing a plan imitated from a video (ORION): point clouds, their registration, the steps, their motion.

``pointclouds`` hands arrays to open3d, ``plane`` finds the table and turns clouds so it is
level, ``registration`` finds an object's rigid motion between two clouds (FPFH features,
RANSAC, then ICP), ``steps`` reads a plan as what to move relative to what and matches a scene to
its keyframe, ``warp`` bends a demonstrated trajectory onto a new start and goal, and
``step_motion`` puts one step's target on its way in a new layout (where it is, where the
reference says it ends, the video's path between).
"""
