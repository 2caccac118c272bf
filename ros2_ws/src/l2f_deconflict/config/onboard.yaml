# Onboard deconfliction parameters of one UAS, as the shipped scenarios fly them.
#   ros2 run l2f_deconflict ca_mpc_node --ros-args -r __ns:=/uas_1 -p uas_id:=1 \
#     --params-file $(ros2 pkg prefix l2f_deconflict)/share/l2f_deconflict/config/onboard.yaml
# (the same file serves trajectory_broadcast_node and l2f_sim's uas_host; uas_id, and
# plan_file for the planner, are per vehicle). config/paper.yaml holds the paper's settings.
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
    separation_margin: 0.04     # resolve against delta + this [m]: tracking budget of both
    tube_margin: 0.02           # CA-MPC tubes shrunk by this [m]
    smooth_inputs: true         # CA-MPC inputs close to the plan's
    segment_separation: true    # separation between the samples too
    avoid_others: 16            # also keep apart from up to this many further UAS (dense fleets)
    candidate_search: 4         # other decisions tried when the policy's leave slack
    terminal_margin: 0.0        # e.g. 0.05: revisions end inside the tube near the plan's velocity (opt-in)
    candidate_scoring: flown    # flown: every candidate solved smooth; lp: scored with the LP (less CPU)
    others_weight_low: 1.0      # with avoid_others: a further UAS' slack against the peer's, CA-MPC_1
    others_weight_high: 0.3     # the same in CA-MPC_2, the pair's last solve
    others_rule: violated       # with avoid_others: further UAS added where a revision meets them (nearest: in every solve)
    adopt_when_clear: true      # zero-slack CA-MPC_1 revisions adopted at once, unproposed (Algorithm 1)
    search_alone_first: false   # true: candidates that separate alone first (less CPU for a few UAS; worse in dense fleets)
    repeat_proposal: true       # an unanswered proposal sent again each cycle (lost messages on lossy links)
    follow_late_proposal: true  # a proposal that came after apply_at followed by the high (slow links)
    high_acts_after_s: 0.5      # a conflict a lower-priority peer leaves unanswered this long: resolved alone [s]
/**/trajectory_broadcast:
  ros__parameters:
    delta: 0.1
    horizon_steps: 40
    rate_hz: 10.0
    validity_s: 0.5
