"""ROS 2 nodes of l2f_planner (the only modules importing rclpy)."""
