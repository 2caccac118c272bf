# Something a node wants in the record: conflicts, resolutions, fallbacks, expiries, collisions.

uint8 LEVEL_INFO = 0
uint8 LEVEL_WARN = 1
uint8 LEVEL_ERROR = 2

std_msgs/Header header
uint32 uas_id                        # reporting UAS (0: not vehicle specific)
uint32 peer_id                       # other UAS involved (0: none)
uint8 level
string code                          # e.g. conflict_detected, resolved, fallback_policy, peer_expired,
                                     # exchange_timeout, collision, bad_input
string detail                        # human-readable
float64 value                        # code-specific figure (e.g. separation [m], latency [s])
