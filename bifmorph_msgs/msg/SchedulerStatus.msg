# Progress of the stability-boundary sweep run by the scheduler.
# Nondimensional as in the paper (gains in nondimensional force per unit w
# or w'; time tau).

# phase of the sweep
uint8 PHASE_IDLE=0          # no sweep running
uint8 PHASE_APPROACHING=1   # stepping a towards the boundary at the current b
uint8 PHASE_BISECTING=2     # narrowing the bracket [a_lower, a_upper]
uint8 PHASE_CONFIRMING=3    # repeating the measurement at the bracket to confirm
uint8 PHASE_RECOVERING=4    # back to a stable a, waiting for the panel to settle
uint8 PHASE_DONE=5          # all b values done
uint8 PHASE_ABORTED=6       # stopped by a request or a fault (see message)

std_msgs/Header header
uint8 phase                 # one of PHASE_* above
string strategy             # name of the sweep strategy in use
float64 a                   # current linear gain a (nondimensional force per unit w)
float64 b                   # current slope gain b (nondimensional force per unit w')
uint32 b_index              # index of the current (station, b) entry of the plan (0-based count)
uint32 b_count              # number of (station, b) entries in the plan (count)
uint32 points_found         # boundary points published so far (count)
float64 growth_rate         # measured growth rate sigma (1/tau, nondimensional); NaN if none
float64[] frequencies       # measured modal frequencies (rad/tau, nondimensional)
float64 predicted_a         # flutter-margin prediction of the boundary a (nondimensional); NaN if none
float64 a_lower             # current bracket, stable side (nondimensional)
float64 a_upper             # current bracket, unstable side (nondimensional)
string message              # human-readable detail
float64 station_position 0.5  # x of the station of the current plan entry (nondimensional, X/l)
