"""L2F foundations used by the planner, the deconfliction and the simulator.

The modules at this level (vehicle model, min-jerk splines, separation geometry, file I/O)
import numpy but never rclpy; the ROS 2 plumbing shared by every node lives in
:mod:`l2f_core.ros`.
"""
