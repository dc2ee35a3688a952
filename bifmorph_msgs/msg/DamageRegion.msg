# One damaged region of the panel (embedded in other messages; no header).
# Nondimensional: x = X/l.

float64 location            # centre of the region (nondimensional, X/l)
float64 width               # width of the region (nondimensional, X/l)
float64 level               # stiffness loss 1 - S_r (dimensionless, in [0, 1))
