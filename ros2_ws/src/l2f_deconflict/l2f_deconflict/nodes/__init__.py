"""ROS 2 nodes and message conversions of l2f_deconflict (the only modules importing rclpy)."""
