"""ROS 2 plumbing shared by every node: main loop, hosting, QoS, executors, readiness, polling."""
