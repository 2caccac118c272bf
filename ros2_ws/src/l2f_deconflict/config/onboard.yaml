# Onboard deconfliction parameters of one UAS, as the shipped scenarios fly them.
#   ros2 run l2f_deconflict ca_mpc_node --ros-args -r __ns:=/uas_1 -p uas_id:=1 \
#     --params-file $(ros2 pkg prefix l2f_deconflict)/share/l2f_deconflict/config/onboard.yaml
# (the same file serves trajectory_broadcast_node and l2f_sim's uas_host; uas_id, and
# plan_file for the planner, are per vehicle). config/paper.yaml holds the paper's settings.
# Every parameter (type, default, unit, range, whether it may change on a running node)
# is listed in docs/parameters.md, generated from the nodes' parameter tables.
/**/ca_mpc:
  ros__parameters:
    delta: 0.1
    horizon_steps: 40
    dt: 0.1
    rate_hz: 10.0
    lead_steps: 2
    validity_s: 0.5
    service_timeout_s: 0.05
    service_wait_s: 5.0
    fleet_size: 0
    peer_wait_s: 10.0
    decide_onboard: false
    fallback_policy: greedy
    backend: highs
    separation_margin: 0.04     # tracking budget of both UAS
    tube_margin: 0.02           # tracking budget of one UAS
    smooth_inputs: true         # inputs a vehicle can track
    segment_separation: true    # no passing through each other between samples
    avoid_others: 16            # dense fleets
    candidate_search: 4         # other decisions when the policy's leave slack
    terminal_margin: 0.0
    candidate_scoring: flown
    others_weight_low: 1.0
    others_weight_high: 0.3
    others_rule: violated
    adopt_when_clear: true      # Algorithm 1: a zero-slack revision needs no answer
    search_alone_first: false
    repeat_proposal: true       # lossy links
    follow_late_proposal: true  # slow links
    high_acts_after_s: 0.5      # asymmetric links
/**/trajectory_broadcast:
  ros__parameters:
    delta: 0.1
    horizon_steps: 40
    rate_hz: 10.0
    validity_s: 0.5
