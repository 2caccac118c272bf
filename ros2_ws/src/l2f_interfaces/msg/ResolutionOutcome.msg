# Algorithm 1, end of an exchange: the higher-priority UAS' answer to a ResolutionProposal.

uint8 OUTCOME_KEPT_PLAN = 0          # not needed: the lower-priority UAS separated alone
uint8 OUTCOME_REVISED = 1            # the higher-priority UAS revised its trajectory, zero slack
uint8 OUTCOME_JOINT = 2              # both revised, slack > 0 but the exact check separates
uint8 OUTCOME_FAILED = 3             # not separated (Algorithm 1: Fail)
uint8 OUTCOME_REJECTED = 4           # stale, duplicated or not addressed to this UAS

std_msgs/Header header
uint32 from_uas                      # higher-priority UAS
uint32 to_uas                        # lower-priority UAS
uint64 exchange_id                   # echoes ResolutionProposal.exchange_id
builtin_interfaces/Time apply_at
uint8 outcome
float64 slack                        # sum of the higher-priority CA-MPC's slack [m]
float64 min_separation               # smallest inf-norm distance of the two outcome trajectories [m]
LookAhead revised                    # the higher-priority UAS' trajectory after the exchange;
                                     # REJECTED as stale: its current look-ahead (retry on it),
                                     # otherwise empty
