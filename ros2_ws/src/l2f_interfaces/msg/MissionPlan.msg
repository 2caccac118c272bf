# A UAS' planned mission trajectory and its robustness tube (published latched, TRANSIENT_LOCAL).

std_msgs/Header header
uint32 uas_id
builtin_interfaces/Time t0           # time of step 0
float64 dt                           # step [s]
float64 rho                          # exact STL robustness = tube radius [m]; < 0: mission not met
bool satisfied                       # rho > 0
float64 plan_time_s                  # wall-clock planning time [s]
string planner_status
geometry_msgs/Point[] positions      # (N+1) [m]
geometry_msgs/Vector3[] velocities   # (N+1) [m/s]
