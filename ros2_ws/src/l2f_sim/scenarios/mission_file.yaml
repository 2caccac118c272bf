# Any mission file (the planner's YAML format: dt, duration, regions, uas) planned and flown
# closed loop with the case study's deconfliction settings:
#   ./l2f sim MISSION.yaml        (a YAML file holding a mission is read as this scenario)
#   ./l2f sim mission_file --set mission=MISSION.yaml
# Each vehicle spawns at its mission's initial state; delta is the mission's.
name: mission_file
description: A mission file planned and flown with the shipped deconfliction settings.
parameters: {mission: ""}
mission: "${mission}"
deconfliction: {enabled: true, policy: lstm, separation_margin: 0.04, tube_margin: 0.02, smooth_inputs: true, segment_separation: true, avoid_others: 3, candidate_search: 4, adopt_when_clear: true, search_alone_first: true}
timing: {start_delay_s: 1.0, settle_s: 1.0, real_time_factor: 1.0}
sim: {setpoint_hold: extrapolate, estimate_jerk: false, track_intended: true}
