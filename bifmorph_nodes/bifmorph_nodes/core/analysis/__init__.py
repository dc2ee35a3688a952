"""Analysis of the loop: stability, boundaries, criticality, and onset from measured signals."""
