# One container per UAS (its planner, trajectory-broadcast and CA-MPC nodes composed in one
# uas_host process) plus the conflict-resolution service: the onboard stack deployed the
# way it would fly, each vehicle on its own host. The plan file comes first, e.g.
#   ./l2f plan ros2_ws/src/l2f_planner/missions/headon_2uas.yaml --out runs/plan.npz
#   docker compose -f docker/compose.yaml up --build
# Setpoints go to /uas_<id>/setpoint (a vehicle driver or the simulator subscribes);
# without /clock every node runs on wall time. Containers share a bridge network; DDS
# discovery stays on that subnet. The CA-MPC settings are those of the shipped scenarios.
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
      ros2 run l2f_sim uas_host --ros-args -r __ns:=/uas_1 -p uas_id:=1 -p fleet_size:=2
      -p plan_file:=/opt/l2f/runs/plan.npz -p start_delay_s:=5.0
      -p separation_margin:=0.04 -p tube_margin:=0.02 -p smooth_inputs:=true
      -p segment_separation:=true -p avoid_others:=3

  uas-2:
    <<: *l2f
    command: >-
      ros2 run l2f_sim uas_host --ros-args -r __ns:=/uas_2 -p uas_id:=2 -p fleet_size:=2
      -p plan_file:=/opt/l2f/runs/plan.npz -p start_delay_s:=5.0
      -p separation_margin:=0.04 -p tube_margin:=0.02 -p smooth_inputs:=true
      -p segment_separation:=true -p avoid_others:=3
