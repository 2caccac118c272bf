# The head-on of headon_2uas with UAS 1, the pair's lower-priority vehicle, on a short-range
# radio: it checks for conflicts only with peers within `range` of it, so it sees the
# head-on too late to resolve it. UAS 2 sees the conflict 4 s ahead and, with
# high_acts_after_s, resolves it alone once UAS 1 has left it unanswered for `after`
# seconds (event unanswered_conflict). `--set after=0`: UAS 2 waits for a proposal that
# comes too late, and the pair loses its separation.
name: headon_short_range
description: Head-on whose lower-priority vehicle detects conflicts only at short range.
parameters: {range: 0.5, after: 0.5}
mission: headon_2uas
delta: 0.1
vehicles:
  - id: 1
    deconfliction: {comm_range: "${range}"}
  - id: 2
deconfliction: {enabled: true, policy: greedy, separation_margin: 0.04, tube_margin: 0.02, smooth_inputs: true, segment_separation: true, avoid_others: 3, candidate_search: 4, adopt_when_clear: true, search_alone_first: true, high_acts_after_s: "${after}"}
timing: {start_delay_s: 1.0, settle_s: 1.0, real_time_factor: 1.0}
sim: {setpoint_hold: extrapolate, estimate_jerk: false, track_intended: true}
