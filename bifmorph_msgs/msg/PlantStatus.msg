# Health and progress of the simulated panel (plant). Nondimensional as in
# the paper: time tau, displacement w = W/h.

# state
uint8 STATE_RUNNING=0       # integrating
uint8 STATE_WAITING=1       # lockstep: waiting for the actuator command
uint8 STATE_SAFE=2          # stopped in a safe state (no force, at rest)
uint8 STATE_TRIPPED=3       # stopped by a fault (see fault)

# mode
uint8 MODE_LOCKSTEP=0       # each step waits for the command answering the last sample
uint8 MODE_REAL_TIME=1      # steps follow the wall clock; late commands are counted

std_msgs/Header header
uint8 state                 # one of STATE_* above
uint64 step                 # current sample index k (count)
float64 sim_time            # simulated time tau (nondimensional)
uint8 mode                  # one of MODE_* above
uint64 late_commands        # commands that arrived after their sample period (count)
uint64 stale_commands       # commands answering an older step than expected (count)
uint64 rejected_commands    # non-finite or malformed commands ignored (count)
float64 max_abs_displacement  # max |w| over the panel so far (nondimensional, W/h)
string fault                # description of the fault; empty: none
string scenario             # name of the active damage scenario
