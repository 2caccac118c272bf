# n UAS evenly spaced on a circle each fly to the antipodal point around a central pillar
# (l2f_planner.generators.circle_swap_document); every path crosses every other one.
# Scale it from the command line: ./l2f sim circle_swap --set n=8
name: circle_swap
description: n UAS swap places across a circle around a central pillar.
parameters: {n: 4, radius: 1.5}
generator: {name: circle_swap, n: "${n}", radius: "${radius}", duration: 4.0}
delta: 0.1
deconfliction: {enabled: true, policy: greedy, separation_margin: 0.04, tube_margin: 0.02, smooth_inputs: true, segment_separation: true, avoid_others: 16, candidate_search: 4, adopt_when_clear: true}
timing: {start_delay_s: 1.0, settle_s: 1.0, real_time_factor: 1.0}
# The controller extrapolates each 10 Hz setpoint with its velocity and acceleration
# (SetpointHold.EXTRAPOLATE, the improvement) instead of holding it as sent (zero_order,
# the faithful default). Measured on headon_2uas with the UAS offset 0.6 m in y, plans
# flown unmodified (peak 1.4 m/s): max deviation from the plan 0.113 m (zero_order),
# 0.073 m (extrapolate), 0.022 m (extrapolate + estimate_jerk). Jerk estimation stays off:
# it differences consecutive accelerations, wrong for the CA-MPC's piecewise-constant
# inputs (with it, a UAS of headon_2uas with deconfliction crashed).
# follow_intended (a vehicle whose setpoints stall flies its intended look-ahead) is
# subsumed by track_intended, which flies every vehicle on it.
# track_intended (an improvement): every vehicle flies its CA-MPC node's newest intended
# look-ahead at each control tick, as an onboard trajectory follower would, its horizontal
# acceleration 0.09 s ahead (the attitude loop's lag; sim.lateral_lead_s). Tracking error
# against the intended trajectory, track_intended off -> on (./l2f sim reports it per UAS,
# "vs intended p99"): case study p50 17 -> 5 mm, p99 81 -> 21 mm; 16-UAS circle swap
# p50 23-24 -> 3-5 mm, p99 96-114 -> 37-69 mm.
sim: {setpoint_hold: extrapolate, estimate_jerk: false, track_intended: true}
