"""L2F deconfliction: conflicts, CA-MPC, MILP, Algorithm 1 and conflict-resolution policies.

Modules at this level are the algorithm core: they import numpy / scipy / osqp / highspy /
torch but never rclpy. Everything that touches ROS lives in :mod:`l2f_deconflict.nodes`.
"""
