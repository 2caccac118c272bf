# Setpoint the onboard stack sends to the vehicle's low-level controller (world frame, ENU).

std_msgs/Header header
geometry_msgs/Point position         # [m]
geometry_msgs/Vector3 velocity       # [m/s]
geometry_msgs/Vector3 acceleration   # feed-forward [m/s^2]
float64 yaw                          # [rad]
