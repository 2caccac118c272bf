#!/bin/bash
# Source ROS 2 Jazzy and the L2F workspace, then run the command.
set -e
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /opt/l2f/ros2_ws/install/setup.bash
exec "$@"
