# The detector's damage map of the whole panel: the boundary points of every station fused
# into one multiple-damage fit (issue 15; core.identification.damage_map.DamageMapResult).
# Nondimensional: x = X/l; levels are stiffness loss 1 - S_r; residual in the units of a.

# status
uint8 STATUS_OK=0             # the map below is valid
uint8 STATUS_FAILED=1         # the fit failed on these points: reason says why; the numbers
                              # are NaN, the arrays empty, damage_detected false,
                              # low_confidence true, points_used the points it failed on

std_msgs/Header header        # stamp on the sim clock when the map was made
uint8 status                  # one of STATUS_* above
string reason                 # STATUS_FAILED: the error (empty when STATUS_OK)
string scenario               # damage scenario the points came from
float64[] locations           # candidate damage locations (nondimensional, X/l)
float64[] levels              # map: level at each candidate (found damage: its level; else
                              # one more damage there fitted to the residual, >= 0)
float64[] level_std           # standard deviation of each level (Cramer-Rao; dimensionless)
bool[] identifiable           # level_std <= identifiable_level_std at each candidate
float64 identifiable_level_std  # the identifiability threshold on level_std (dimensionless)
FoundDamage[] damages         # the selected damages, by location (empty: no damage)
bool damage_detected          # true when at least one damage was selected
float64[] stations            # stations that contributed points (nondimensional, X/l)
uint32 points_used            # boundary points fitted (count)
float64 chi2                  # weighted misfit of the selected fit (dimensionless)
uint32 dof                    # its degrees of freedom: points - 2 x damages, at least 1
float64 fit_probability       # chi-square tail probability of chi2 (small: misfit)
uint32[] selection_damages    # model selection: every damage count K tried (count) ...
float64[] selection_chi2      # ... and the chi2 of its best refined fit (dimensionless)
bool low_confidence           # fit rejected, a model solve failed, or a damage where the map
                              # is not identifiable
float64 residual              # rms misfit of the boundary (nondimensional, units of a)
string summary                # human-readable summary
