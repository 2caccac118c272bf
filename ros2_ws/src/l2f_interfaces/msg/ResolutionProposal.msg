# Algorithm 1, step 2 -> 3: the lower-priority UAS tells the higher-priority one what it did.

std_msgs/Header header
uint32 from_uas                      # lower-priority UAS (UAS 1 of the paper)
uint32 to_uas                        # higher-priority UAS (UAS 2 of the paper)
uint64 exchange_id                   # unique per (from_uas) exchange; replies echo it
uint32 from_lookahead_sequence       # sequences of the two look-aheads the conflict was found in
uint32 to_lookahead_sequence
builtin_interfaces/Time apply_at     # step boundary at which both UAS adopt the outcome
uint8[] decisions                    # one SeparationFace value per step
string policy                        # conflict-resolution policy that produced the decisions
float64 slack                        # sum of the lower-priority CA-MPC's slack [m]
bool needs_peer                      # slack > 0: the higher-priority UAS must solve too
bool adopted                         # already adopted, zero slack (adopt_when_clear): a notice, no answer
LookAhead revised                    # the lower-priority UAS' revised trajectory
