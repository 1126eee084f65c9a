"""Executing a plan imitated from a video (ORION): point clouds, their registration, and trajectory warping.

``pointclouds`` hands arrays to open3d, ``plane`` finds the table and turns clouds so it is
level, ``registration`` finds an object's rigid motion between two clouds (FPFH features,
RANSAC, then ICP), and ``warp`` bends a demonstrated trajectory onto a new start and goal.
"""
