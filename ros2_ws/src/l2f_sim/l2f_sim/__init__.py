"""L2F simulator: PyBullet Crazyflie 2.x vehicles, a vectorised cascaded controller, fleets.

Modules at this level never import rclpy; the simulator node lives in :mod:`l2f_sim.nodes`.
"""
