# Lockstep lease the scheduler grants the controller (scheduler -> controller):
# the controller answers a SensorSample only if its step lies below
# answer_before and it has received the gains numbered gains_sequence (or
# newer). The scheduler moves the bound every few dozen samples it has
# analysed, so the loop never runs past a step the scheduler has not cleared
# and gains decided on sample k apply from step k + 1 + lead whatever the
# load. Real-time mode (or a rig driver) cannot wait: there the scheduler
# grants UNLIMITED.

uint64 UNLIMITED=18446744073709551615  # no bound: answer every sample

std_msgs/Header header
uint64 answer_before        # first SensorSample.step the controller must not answer yet (count)
uint32 gains_sequence       # FeedbackGains.sequence the answers below the bound need (count)
