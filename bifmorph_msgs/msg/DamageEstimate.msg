# Damage identified from the measured stability boundary by the detector.
# Nondimensional: x = X/l; levels are stiffness loss 1 - S_r (S_r = damaged
# over healthy stiffness ratio); residual in the units of a.

# method
uint8 METHOD_MODEL_BASED=0  # fit of the panel model's boundary to the measured points
uint8 METHOD_MODEL_LESS=1   # comparison with a healthy baseline boundary only

# status
uint8 STATUS_OK=0           # the estimate below is valid
uint8 STATUS_FAILED=1       # the estimator failed on these points: reason says why; the
                            # numbers are NaN, the arrays empty, damage_detected false,
                            # low_confidence true, points_used the points it failed on

std_msgs/Header header
uint8 method                # one of METHOD_* above
uint8 status                # one of STATUS_* above
string reason               # STATUS_FAILED: the error (empty when STATUS_OK)
string scenario             # damage scenario the data came from
float64[] locations         # candidate damage locations (nondimensional, X/l)
float64[] levels            # estimated loss 1 - S_r at each location (dimensionless)
float64[] level_std         # standard deviation of each level (dimensionless)
bool[] identifiable         # whether each location is identifiable from the data
float64 best_location       # most likely location (nondimensional, X/l)
float64 best_location_std   # its standard deviation (nondimensional, X/l)
float64 best_level          # loss 1 - S_r at best_location (dimensionless)
float64 best_level_std      # its standard deviation (dimensionless)
float64[] identifiable_set  # locations consistent with the data (nondimensional, X/l)
bool damage_detected        # true when the data reject the healthy panel
bool low_confidence         # true when too few or too noisy points were used
float64 residual            # rms misfit of the boundary (nondimensional, same units as a)
uint32 points_used          # number of boundary points used (count)
float64 boundary_shift      # model-less: mean relative shift of a vs baseline (dimensionless)
string summary              # human-readable summary
