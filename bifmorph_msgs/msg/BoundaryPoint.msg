# One point of the closed-loop stability boundary in the (a, b) gain plane.
# Nondimensional as in the paper: gains in force per unit w or w', time tau,
# w = W/h, x = X/l.

# kind of bifurcation
uint8 KIND_HOPF=0           # complex pair crosses: oscillatory (flutter-like) onset
uint8 KIND_PITCHFORK=1      # real eigenvalue crosses, symmetric: static (divergence) onset
uint8 KIND_FOLD=2           # saddle-node of limit cycles / equilibria

std_msgs/Header header
uint8 kind                  # one of KIND_* above
float64 a                   # boundary value of the linear gain a (nondimensional)
float64 b                   # slope gain b at which it was found (nondimensional)
float64 a_lower             # confidence interval on a, lower end (nondimensional)
float64 a_upper             # confidence interval on a, upper end (nondimensional)
float64 confidence_level    # probability covered by [a_lower, a_upper] (e.g. 0.95)
float64 frequency           # oscillation frequency at onset (rad/tau); NaN if not measured
float64 amplitude           # limit-cycle amplitude of w at x_s (W/h); NaN if not measured
bool subcritical            # true when the onset jumps to a finite-amplitude cycle
bool confirmed              # false: the confirmation disagreed with the bracket (low confidence)
string scenario             # damage scenario the point belongs to
float64 control_period      # sampling period h of the loop (nondimensional time tau)
float64 sensor_location     # x_s (nondimensional, X/l)
float64 actuator_location   # x_a (nondimensional, X/l)
uint32 index                # index of the point within its sweep (0-based count)
float64 station_position 0.5  # x of the station the point was measured at (nondimensional,
                            # X/l); 0.5 in bags recorded before stations
