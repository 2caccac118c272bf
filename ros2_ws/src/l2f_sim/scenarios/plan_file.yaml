# Any plan file (.npz: dt, uas_ids, positions, velocities, rho, plan_time_s; what
# ./l2f plan writes) flown closed loop with the case study's deconfliction settings:
#   ./l2f sim PLAN.npz            (a path ending in .npz is read as this scenario)
#   ./l2f sim plan_file --set plan=PLAN.npz
# Each vehicle spawns at its plan's first position; delta is the plan file's own ``delta``
# key when it has one, else 0.1 m. A plan file keeping its mission (``mission_yaml``, as
# ./l2f plan writes it) is scored on the mission's formulas; one without, on its tubes.
name: plan_file
description: A plan file flown as it is, with the shipped deconfliction settings.
parameters: {plan: ""}
plan: "${plan}"
deconfliction: {enabled: true, policy: lstm, separation_margin: 0.04, tube_margin: 0.02, smooth_inputs: true, segment_separation: true, avoid_others: 3, candidate_search: 4, adopt_when_clear: true, search_alone_first: true}
timing: {start_delay_s: 1.0, settle_s: 1.0, real_time_factor: 1.0}
sim: {setpoint_hold: extrapolate, estimate_jerk: false, track_intended: true}
