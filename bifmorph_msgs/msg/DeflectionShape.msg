# Deflection of the whole panel at one instant (for display and recording).
# Nondimensional as in the paper: time tau, x = X/l, w = W/h.

std_msgs/Header header
uint64 step                 # sample index k (count)
float64 sim_time            # simulated time tau (nondimensional)
float64[] x                 # node positions (nondimensional, X/l, in [0, 1])
float64[] w                 # deflection at the nodes (nondimensional, W/h)
float64[] velocity          # dw/dtau at the nodes (nondimensional)
