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
# composed UAS process' CPU in a 16-UAS fleet; flat arrays convert with one memcpy.
# float32, not float64, and tube centres only where they differ from the positions: a
# look-ahead of the plan (N = 40) is then 1,064 bytes serialised and travels in one
# 1,500-byte Ethernet frame, where float64 with every centre took 3,044 bytes, three IP
# fragments, and a look-ahead is lost if any of them is (on a radio link losing 25 % of
# its frames, 58 % of look-aheads against 25 %). The rounding is 4 um at 100 m.
float32[] positions      # (N+1) x 3 intended positions [m]
float32[] velocities     # (N+1) x 3 intended velocities [m/s]
float32[] tube_centers   # M x 3 mission-plan positions of steps 0..M-1 (0 <= M <= N+1), the
                         # tube's centres; from step M on they are the positions (the UAS
                         # flies its plan there), so a look-ahead of the plan sends none
