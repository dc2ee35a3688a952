# One damage of the detector's multiple-damage fit (embedded in DamageMap; no header).
# Nondimensional: x = X/l; levels are stiffness loss 1 - S_r.

float64 location              # candidate node of the damage (nondimensional, X/l)
float64 location_std          # its spread over the location profile (nondimensional, X/l)
float64 level                 # stiffness loss 1 - S_r there (dimensionless)
float64 level_std             # its standard deviation, joint over all found damages
float64[] consistent_locations  # candidates not rejected at 95 % against the best (X/l)
float64[] split_locations     # candidates where a part of it may lie if it is two nearby
                              # damages, each at least 3 identifiable stds (X/l; may be empty)
