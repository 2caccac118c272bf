# One container per UAS plus the conflict-resolution service and the simulator.
#   docker compose -f docker/compose.yaml up --build
# Containers share a bridge network; DDS discovery stays on that subnet.
x-l2f: &l2f
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: l2f:latest
  environment:
    ROS_DOMAIN_ID: "42"
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
  volumes:
    - ../runs:/opt/l2f/runs

services:
  conflict-resolution:
    <<: *l2f
    command: >-
      ros2 run l2f_deconflict conflict_resolution_server
      --ros-args -r __ns:=/l2f -p policy:=greedy

  uas-1:
    <<: *l2f
    command: >-
      bash -c "ros2 run l2f_planner planner_node --ros-args -r __ns:=/uas_1
      -p uas_id:=1 -p plan_file:=/opt/l2f/runs/plan.npz &
      ros2 run l2f_deconflict trajectory_broadcast_node --ros-args -r __ns:=/uas_1 -p uas_id:=1"

  uas-2:
    <<: *l2f
    command: >-
      bash -c "ros2 run l2f_planner planner_node --ros-args -r __ns:=/uas_2
      -p uas_id:=2 -p plan_file:=/opt/l2f/runs/plan.npz &
      ros2 run l2f_deconflict trajectory_broadcast_node --ros-args -r __ns:=/uas_2 -p uas_id:=2"
