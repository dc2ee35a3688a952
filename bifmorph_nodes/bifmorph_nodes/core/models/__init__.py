"""Models: the plant contract and the plants (the panel of Section 3, the 2-DOF and 1-DOF)."""
