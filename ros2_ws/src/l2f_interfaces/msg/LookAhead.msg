# Look-ahead trajectory one UAS broadcasts to its peers (10 Hz): steps k = 0..N at t0 + k * dt.
# Positions [m] and velocities [m/s] in the world frame header.frame_id (ENU, REP-103).

uint8 SOURCE_PLAN = 0      # the mission plan itself
uint8 SOURCE_REVISED = 1   # a trajectory revised by collision avoidance

std_msgs/Header header     # stamp: when sent; frame_id: world frame (e.g. "map")
uint32 uas_id
int32 priority             # Algorithm 1: the lower value yields first (ties: lower uas_id yields)
uint32 sequence            # increments with every broadcast of this UAS
uint8 source
builtin_interfaces/Time t0 # time of step 0
float64 dt                 # step [s]
float64 rho                # robustness-tube radius of the mission plan [m], inf-norm
float64 validity           # the look-ahead expires this long after t0 [s]
# Trajectories as flat row-major (N+1) x 3 arrays: x0 y0 z0 x1 y1 z1 ... A look-ahead is
# sent 10 times a second to every peer; as geometry_msgs/Point[] each step costs a Python
# object per point in rclpy, which made building and reading look-aheads a third of a
# composed UAS process' CPU in a 16-UAS fleet. float64[] converts with one memcpy.
float64[] positions      # (N+1) x 3 intended positions [m]
float64[] velocities     # (N+1) x 3 intended velocities [m/s]
float64[] tube_centers   # (N+1) x 3 mission-plan positions the tube is built on; empty = positions
