# A batch of consecutive answered samples for observers that need the signal
# but not each sample on its own (the monitor): one message per trace_batch
# samples instead of one per sample. Published by the plant after the loop's
# own messages; sensor/sample and actuator/command stay as they are.
# Nondimensional as in the paper (time tau, w = W/h, x = X/l).

std_msgs/Header header      # stamp: sim time of the first sample
uint64 first_step           # SensorSample.step of the first entry (count)
float64 first_time          # simulated time tau of the first entry; entry i is at
                            # first_time + i * control_period
float64 control_period      # sampling period h of the loop (nondimensional time tau)
float64 sensor_location     # x_s (nondimensional, X/l, in (0, 1))
float64[] displacement      # w at x_s of each sample (nondimensional, W/h)
float64[] slope             # w' at x_s of each sample (nondimensional)
float64[] force             # force applied in answer to each sample (nondimensional)
float64 station_position 0.5  # x of the active station of every entry (nondimensional, X/l);
                            # 0.5 in bags recorded before stations
