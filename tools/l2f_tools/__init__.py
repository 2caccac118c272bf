"""Project tools behind ./l2f that belong to no single ROS package (demo, system glue)."""
