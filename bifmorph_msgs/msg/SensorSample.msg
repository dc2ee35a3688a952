# One sample of the panel's sensor, published by the plant at every control
# period. All quantities are nondimensional as in the paper: time tau,
# displacement w = W/h (h = panel thickness), position x = X/l (l = length).

std_msgs/Header header
uint64 step                 # sample index k (dimensionless count, 0-based)
float64 sim_time            # simulated time tau at the sample (nondimensional)
float64 displacement        # w at x_s (nondimensional, W/h)
float64 slope               # w' = dw/dx at x_s (nondimensional)
float64 sensor_location     # x_s (nondimensional, X/l, in (0, 1))
float64 control_period      # sampling period h of the loop (nondimensional time tau)
float64 station_position 0.5  # x of the active station: the collocated sensor/actuator pair
                            # read (nondimensional, X/l); 0.5 in bags recorded before stations
