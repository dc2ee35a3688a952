# Feedback law the scheduler asks the controller to apply (scheduler ->
# controller). The point force at x_a is
#   f = a*w + b*w' + beta*w^3 - gamma*w^5
# with w, w' measured at x_s. All quantities nondimensional as in the paper
# (force nondimensionalised like the panel's load; w = W/h; x = X/l).

std_msgs/Header header
uint32 sequence             # increments with every new set of gains (count)
float64 a                   # linear displacement gain (nondimensional force per unit w)
float64 b                   # slope gain (nondimensional force per unit w')
float64 beta                # cubic gain (nondimensional force per unit w^3)
float64 gamma               # quintic gain, enters as -gamma*w^5 (nondimensional force per unit w^5)
float64 force_limit         # actuator saturation |f| <= force_limit (nondimensional force); <= 0 or inf: none
bool enabled                # false: feedback cut, zero force
float64 kick_force          # extra force added to f to probe the plant (nondimensional force)
uint32 kick_samples         # number of samples the kick lasts, from apply_from_step (count); 0: no kick
uint64 apply_from_step      # first SensorSample.step these gains answer (count); 0: at once
float64 station_position    # x of the station to close the loop at (nondimensional, X/l);
                            # 0 (unset): the station of each sample
