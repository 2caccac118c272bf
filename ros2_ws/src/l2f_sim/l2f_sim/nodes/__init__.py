"""ROS 2 nodes of l2f_sim (the only modules importing rclpy)."""
