# Onboard deconfliction parameters of one UAS, as the paper has them (Algorithm 1 as published).
#   ros2 run l2f_deconflict ca_mpc_node --ros-args -r __ns:=/uas_1 -p uas_id:=1 \
#     --params-file $(ros2 pkg prefix l2f_deconflict)/share/l2f_deconflict/config/paper.yaml
# (the same file serves trajectory_broadcast_node and l2f_sim's uas_host; uas_id, and
# plan_file for the planner, are per vehicle). config/onboard.yaml holds the shipped settings.
# Every parameter (type, default, unit, range, whether it may change on a running node)
# is listed in docs/parameters.md, generated from the nodes' parameter tables.
/**/ca_mpc:
  ros__parameters:
    delta: 0.1                  # minimum separation, inf-norm [m]
    horizon_steps: 40           # look-ahead / CA-MPC steps N
    dt: 0.1                     # grid step [s]
    rate_hz: 10.0               # cycle rate [Hz]
    lead_steps: 2               # apply_at this many step boundaries ahead
    validity_s: 0.5             # look-ahead validity [s]
    service_timeout_s: 0.05     # wait for the conflict-resolution service [s]
    service_wait_s: 5.0         # before t = 0: wait this long for the service to be matched [s, wall]
    fleet_size: 0               # before t = 0: wait to discover this many UAS' look-ahead broadcasters (0: do not)
    peer_wait_s: 10.0           # ... at most this long, then a peers_missing event [s, wall]
    decide_onboard: false       # true: this node runs the policy itself (no service round trip)
    fallback_policy: greedy     # decided locally when the service is missing or late
    backend: highs              # CA-MPC LP solver
    separation_margin: 0.0      # the paper: none
    tube_margin: 0.0
    smooth_inputs: false        # the pure-slack LP
    segment_separation: false   # constraints at the samples only
    avoid_others: 0             # pairwise CA-MPCs
    candidate_search: 0         # the policy's decisions only
    terminal_margin: 0.0        # no terminal constraint
    candidate_scoring: flown    # only used with candidate_search > 0 and smooth_inputs
    others_weight_low: 1.0      # only used with avoid_others > 0
    others_weight_high: 0.3     # only used with avoid_others > 0
    others_rule: violated       # only used with avoid_others > 0
    adopt_when_clear: true      # Algorithm 1: UAS 1 alone separated, nothing sent
    search_alone_first: false   # only used with candidate_search > 0
    repeat_proposal: false      # Algorithm 1: one proposal an exchange
    follow_late_proposal: false # Algorithm 1: a late message is refused
    high_acts_after_s: 0.0      # Algorithm 1: the high waits for the low
/**/trajectory_broadcast:
  ros__parameters:
    delta: 0.1
    horizon_steps: 40
    rate_hz: 10.0
    validity_s: 0.5
