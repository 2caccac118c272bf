"""L2F planner: STL missions, robustness, min-jerk trajectories and the Fly-by-logic optimiser.

Modules at this level never import rclpy; the planner node lives in :mod:`l2f_planner.nodes`.
"""
